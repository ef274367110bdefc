"""Build the object dataset: procedural or real meshes, canonical, repaired, augmented, split."""

from __future__ import annotations

import typer


def main(
    params: str = typer.Option("params.yaml", help="params file (sections base and augment)"),
    out: str = typer.Option("artifacts/augment", help="output folder (replaced atomically)"),
) -> None:
    """Make artifacts/augment: meshes/*.ply, objects.parquet, metrics.json, contact_sheet.png."""
    from fgcore.config import load_stage
    from fgcore.dataset.config import AugmentConfig
    from fgcore.dataset.pipeline import run_augment

    base, cfg = load_stage(params, "augment", AugmentConfig)
    run_augment(base, cfg, out)
