"""Render single table-top depth views of every object as a camera recording (views.mcap)."""

from __future__ import annotations

import typer


def main(
    params: str = typer.Option("params.yaml", help="params file (sections base and render)"),
    objects: str = typer.Option("artifacts/augment/objects.parquet", help="objects table written by the augment stage"),
    out: str = typer.Option("artifacts/render", help="output folder (replaced atomically)"),
) -> None:
    """Make artifacts/render: views.mcap, views.parquet, contact_sheet.png, metrics.json."""
    from fgcore.config import load_stage
    from fgcore.render.config import RenderConfig
    from fgcore.render.run import run_render

    base, cfg = load_stage(params, "render", RenderConfig)
    run_render(base, cfg, out, objects_path=objects)
