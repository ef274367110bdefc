"""``funcgrasp experiments``: Table I over all DVC experiments (ablations, variants) in one Markdown file."""

from __future__ import annotations

from typing import Optional

import typer


def main(
    out: str = typer.Option("artifacts/experiments.md", help="Markdown file to write (atomically)"),
    params: str = typer.Option("params.yaml", help="params file (base.categories gives the columns)"),
    baseline: Optional[str] = typer.Option(None, help="experiment the others are compared with (default: workspace)"),
    rev: Optional[str] = typer.Option(None, help="the commit the experiments were run from (default: HEAD)"),
) -> None:
    """Table I for every `dvc exp` experiment (FuncGrasp per experiment, the baselines of the baseline row), with 95% intervals."""
    # deferred: CLI start-up (fgcore.cli imports this module; fgcore.evaluation.run loads pyarrow, trimesh, scipy)
    from fgcore.config import load_stage
    from fgcore.evaluation.experiments import write_experiments
    from fgcore.evaluation.run import EvaluateConfig

    base, _ = load_stage(params, "evaluate", EvaluateConfig)
    text = write_experiments(out, tuple(base.categories), baseline, rev=rev)
    typer.echo(text)
