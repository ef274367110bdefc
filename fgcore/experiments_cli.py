"""``funcgrasp experiments``: Table I over all DVC experiments (ablations, variants) in one Markdown file."""

from __future__ import annotations

from typing import Optional

import typer

from fgcore.lazy import lazy

config = lazy("fgcore.config")
experiments = lazy("fgcore.evaluation.experiments")
evaluation_run = lazy("fgcore.evaluation.run")


def main(
    out: str = typer.Option("artifacts/experiments.md", help="Markdown file to write (atomically)"),
    params: str = typer.Option("params.yaml", help="params file (base.categories gives the columns)"),
    baseline: Optional[str] = typer.Option(None, help="experiment the others are compared with (default: workspace)"),
    rev: Optional[str] = typer.Option(None, help="the commit the experiments were run from (default: HEAD)"),
) -> None:
    """Table I for every `dvc exp` experiment (FuncGrasp per experiment, the baselines of the baseline row), with 95% intervals."""
    base, _ = config.load_stage(params, "evaluate", evaluation_run.EvaluateConfig)
    text = experiments.write_experiments(out, tuple(base.categories), baseline, rev=rev)
    typer.echo(text)
