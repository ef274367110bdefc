"""Source grasp labels for one category: ACRONYM h5 or our antipodal sampler + simulator."""

from __future__ import annotations

import typer


def main(
    category: str = typer.Option(..., help="category to annotate (a name under params.yaml categories)"),
    params: str = typer.Option("params.yaml", help="params file (sections base, annotate_source, sim)"),
    objects: str = typer.Option("artifacts/augment/objects.parquet", help="objects table of the augment stage (procedural mode)"),
    out: str = typer.Option("artifacts/annotate_source", help="output root; writes <out>/<category>/ atomically"),
) -> None:
    """Make artifacts/annotate_source/<category>: source_grasps.parquet, source.h5, mesh.ply, grasps.png, grasps.mcap; <category>.metrics.json beside it."""
    from pathlib import Path

    from fgcore import gripper
    from fgcore.config import from_dict, load_params, load_stage
    from fgcore.labelling.source import AnnotateSourceConfig, annotate_source, write_source
    from fgcore.sim.config import SimConfig

    base, cfg = load_stage(params, "annotate_source", AnnotateSourceConfig)
    base.category(category)  # an unknown name is a one-line error naming the registry
    gripper.activate(load_params(params).get("gripper"))  # the hand of every grasp below
    sim = from_dict(SimConfig, load_params(params).get("sim"), "sim")
    labels = annotate_source(category, base, cfg, sim, objects)
    write_source(labels, category, Path(out) / category, cfg, sim)
