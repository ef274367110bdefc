"""Score predict on one category's real ACRONYM objects: FleX labels and, optionally, the true meshes."""

from __future__ import annotations

import typer


def main(
    category: str = typer.Option(..., help="category (a name under params.yaml categories)"),
    params: str = typer.Option("params.yaml", help="params file (sections base, evaluate_real, predict, transfer, sim, infer_geometry, render, gripper)"),
    artifacts: str = typer.Option("artifacts", help="root of the trained bundle (the artifacts/ layout)"),
    out: str = typer.Option("artifacts/evaluate_real", help="output root; writes <out>/<category>/ atomically"),
) -> None:
    """Make artifacts/evaluate_real/<category>: rows.parquet, report.md; <category>.metrics.json beside it."""
    from pathlib import Path

    from fgcore.config import from_dict, load_params, load_stage
    from fgcore.evaluation.real import EvaluateRealConfig, run_evaluate_real
    from fgcore.predict.bundle import Bundle
    from fgcore.predict.settings import make_settings
    from fgcore.render.config import RenderConfig

    base, cfg = load_stage(params, "evaluate_real", EvaluateRealConfig)
    base.category(category)  # an unknown name is a one-line error naming the registry
    p = load_params(params)
    settings = make_settings(base, p.get("predict"), p.get("transfer"), p.get("sim"), p.get("infer_geometry"), p.get("gripper"))
    render = from_dict(RenderConfig, p.get("render"), "render")
    run_evaluate_real(settings, cfg, render, category, Bundle(Path(artifacts)), Path(out) / category)
