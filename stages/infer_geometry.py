"""Per test view: 7-DoF pose, completed mesh, shape confidence, metrics against the true shape."""

from __future__ import annotations

import typer


def main(
    category: str = typer.Option(..., help="category to run (a name under params.yaml categories)"),
    params: str = typer.Option("params.yaml", help="params file (sections base, train_completion, infer_geometry)"),
    objects: str = typer.Option("artifacts/augment/objects.parquet", help="objects table (true meshes for metrics)"),
    views: str = typer.Option("artifacts/render/views.mcap", help="views recording; its test-split views are used"),
    models: str = typer.Option("artifacts", help="folder holding train_pose/ and train_completion/"),
    root: str = typer.Option(".", help="folder the objects table's mesh paths are relative to (the repo root)"),
    out: str = typer.Option("artifacts/infer_geometry", help="output root; writes <out>/<category>/"),
) -> None:
    """Make artifacts/infer_geometry/<category>: geometry.parquet, meshes/, fields/, scene.mcap, completion.png; <category>.metrics.json beside it."""
    from pathlib import Path

    from fgcore.artifacts import SIDECARS, atomic_dir, require
    from fgcore.config import load_stage
    from fgcore.geometry.config import InferGeometryConfig, TrainCompletionConfig
    from fgcore.geometry.infer import run_stage

    base, cfg = load_stage(params, "infer_geometry", InferGeometryConfig)
    base.category(category)  # an unknown name is a one-line error naming the registry
    _, comp_cfg = load_stage(params, "train_completion", TrainCompletionConfig, category)  # as train_completion ran for it
    pose_path = require(Path(models) / "train_pose" / category / "model.pt", "train_pose")
    comp_path = require(Path(models) / "train_completion" / category / "model.pt", "train_completion")
    require(objects, "augment"), require(views, "render")
    final = Path(out) / category
    with atomic_dir(final, SIDECARS) as tmp:
        run_stage(base, cfg, comp_cfg, category, objects, views, pose_path, comp_path, tmp, final, root=root)
