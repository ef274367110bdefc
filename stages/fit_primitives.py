"""Fit the category's unsupervised sphere primitives (DualSDF-style auto-decoder) and label surface points."""

from __future__ import annotations

import typer


def main(
    category: str = typer.Option(..., help="category to fit (a name under params.yaml categories)"),
    params: str = typer.Option("params.yaml", help="params file (sections base and fit_primitives)"),
    objects: str = typer.Option("artifacts/augment/objects.parquet", help="objects table from `augment`"),
    out: str = typer.Option("", help="output folder (default artifacts/fit_primitives/<category>; replaced atomically)"),
) -> None:
    """Make artifacts/fit_primitives/<category>: decoder.pt, primitives/labels/shapes.parquet, PNG; <category>.metrics.json beside it."""
    from fgcore.config import load_stage
    from fgcore.primitives.config import FitPrimitivesConfig
    from fgcore.primitives.pipeline import run_fit_primitives

    base, cfg = load_stage(params, "fit_primitives", FitPrimitivesConfig, category)  # + its overrides; unknown: one-line error
    run_fit_primitives(base, cfg, category, objects, out or f"artifacts/fit_primitives/{category}")
