"""Train the category-level 7-DoF pose estimator on the partial clouds of training views."""

from __future__ import annotations

import typer


def main(
    category: str = typer.Option(..., help="category to train (a name under params.yaml categories)"),
    params: str = typer.Option("params.yaml", help="params file (sections base and train_pose)"),
    objects: str = typer.Option("artifacts/augment/objects.parquet", help="objects table of the augment stage"),
    views: str = typer.Option("artifacts/render/views.mcap", help="views recording of the render stage"),
    root: str = typer.Option(".", help="folder the objects table's mesh paths are relative to (the repo root)"),
    out: str = typer.Option("artifacts/train_pose", help="output root; writes <out>/<category>/"),
) -> None:
    """Make artifacts/train_pose/<category>: model.pt; beside it <category>.metrics.json (test split) and <category>.curves/."""
    from pathlib import Path

    from fgcore.artifacts import SIDECARS, atomic_dir, require
    from fgcore.config import load_stage
    from fgcore.geometry.config import TrainPoseConfig
    from fgcore.geometry.train import run_train_pose

    base, cfg = load_stage(params, "train_pose", TrainPoseConfig, category)  # + its overrides; unknown: one-line error
    require(objects, "augment"), require(views, "render")
    with atomic_dir(Path(out) / category, SIDECARS) as tmp:
        run_train_pose(base, cfg, category, objects, views, tmp, root=root)
