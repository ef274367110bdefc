"""Train the point part-segmentation network that predicts primitive labels, per category."""

from __future__ import annotations

import typer


def main(
    category: str = typer.Option(..., help="category to train (a name under params.yaml categories)"),
    params: str = typer.Option("params.yaml", help="params file (sections base and train_segmentation)"),
    objects: str = typer.Option("artifacts/augment/objects.parquet", help="objects table from `augment` (keypoints)"),
    fit: str = typer.Option("", help="fit_primitives folder (default artifacts/fit_primitives/<category>)"),
    out: str = typer.Option("", help="output folder (default artifacts/train_segmentation/<category>; replaced atomically)"),
) -> None:
    """Make artifacts/train_segmentation/<category>: model.pt, PNG; beside it <category>.metrics.json and <category>.curves/."""
    from fgcore.config import load_stage
    from fgcore.primitives.config import TrainSegmentationConfig
    from fgcore.primitives.pipeline import run_train_segmentation

    base, cfg = load_stage(params, "train_segmentation", TrainSegmentationConfig, category)  # + its overrides; unknown: one-line error
    run_train_segmentation(
        base, cfg, category, objects, fit or f"artifacts/fit_primitives/{category}", out or f"artifacts/train_segmentation/{category}"
    )
