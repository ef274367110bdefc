"""Transfer the source NSGF to every chosen test target of one category (paper Sec. III-C)."""

from __future__ import annotations

import typer


def main(
    category: str = typer.Option(..., help="category (a name under params.yaml categories)"),
    params: str = typer.Option("params.yaml", help="params file (sections base, transfer, sim)"),
    artifacts: str = typer.Option("artifacts", help="root of the upstream artifacts"),
    out: str = typer.Option("artifacts/transfer", help="output root; writes <out>/<category>/ atomically"),
) -> None:
    """Make artifacts/transfer/<category>: targets.parquet, grasps/<view>/<method>.parquet, nsgf/, figures/, scene.mcap; <category>.metrics.json beside it."""
    from pathlib import Path

    from fgcore import gripper
    from fgcore.config import from_dict, load_params, load_stage
    from fgcore.sim.config import SimConfig
    from fgcore.transfer.pipeline import TransferConfig
    from fgcore.transfer.run import TransferInputs, run_transfer

    base, cfg = load_stage(params, "transfer", TransferConfig)
    base.category(category)  # an unknown name is a one-line error naming the registry
    gripper.activate(load_params(params).get("gripper"))  # the hand of every grasp below
    sim = from_dict(SimConfig, load_params(params).get("sim"), "sim")
    run_transfer(base, cfg, sim, category, TransferInputs.default(category, artifacts), Path(out) / category)
