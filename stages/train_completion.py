"""Train the TSDF -> occupancy shape-completion network (true, estimated and perturbed poses)."""

from __future__ import annotations

import typer


def main(
    category: str = typer.Option(..., help="category to train (a name under params.yaml categories)"),
    params: str = typer.Option("params.yaml", help="params file (sections base and train_completion)"),
    objects: str = typer.Option("artifacts/augment/objects.parquet", help="objects table of the augment stage"),
    views: str = typer.Option("artifacts/render/views.mcap", help="views recording of the render stage"),
    pose_model: str = typer.Option("artifacts/train_pose/{category}/model.pt", help="pose model of train_pose"),
    root: str = typer.Option(".", help="folder the objects table's mesh paths are relative to (the repo root)"),
    out: str = typer.Option("artifacts/train_completion", help="output root; writes <out>/<category>/"),
) -> None:
    """Make artifacts/train_completion/<category>: model.pt; beside it <category>.metrics.json (test split) and <category>.curves/."""
    from pathlib import Path

    from fgcore.artifacts import SIDECARS, atomic_dir, require
    from fgcore.config import load_stage
    from fgcore.geometry.config import TrainCompletionConfig
    from fgcore.geometry.train import run_train_completion

    base, cfg = load_stage(params, "train_completion", TrainCompletionConfig, category)  # + its overrides; unknown: one-line error
    pose_path = require(pose_model.format(category=category), "train_pose")
    require(objects, "augment"), require(views, "render")
    with atomic_dir(Path(out) / category, SIDECARS) as tmp:
        run_train_completion(base, cfg, category, objects, views, pose_path, tmp, root=root)
