"""Fit the source object's Neural Surface Grasping Field for one category (paper Sec. III-B)."""

from __future__ import annotations

import typer


def main(
    category: str = typer.Option(..., help="category (a name under params.yaml categories)"),
    params: str = typer.Option("params.yaml", help="params file (sections base, fit_source, sim)"),
    source: str = typer.Option("artifacts/annotate_source", help="annotate_source root (<source>/<category>/source_grasps.parquet, mesh.ply)"),
    completion: str = typer.Option("artifacts/train_completion", help="train_completion root (<completion>/<category>/model.pt)"),
    out: str = typer.Option("artifacts/fit_source", help="output root; writes <out>/<category>/ atomically"),
    simulate: bool = typer.Option(True, help="simulate the inferred grasps (sim_* metrics)"),
) -> None:
    """Make artifacts/fit_source/<category>: nsgf.pt, field.npz, grasps.parquet, field.png, field.mcap; <category>.metrics.json, .history.csv beside it."""
    from pathlib import Path

    from fgcore import gripper
    from fgcore.config import from_dict, load_params, load_stage
    from fgcore.nsgf.source import FitSourceConfig, run_fit_source
    from fgcore.sim.config import SimConfig

    base, cfg = load_stage(params, "fit_source", FitSourceConfig)
    base.category(category)  # an unknown name is a one-line error naming the registry
    gripper.activate(load_params(params).get("gripper"))  # the hand of every grasp below
    sim = from_dict(SimConfig, load_params(params).get("sim"), "sim") if simulate else None
    run_fit_source(category, base, cfg, sim, Path(source) / category, Path(completion) / category / "model.pt", Path(out) / category)
