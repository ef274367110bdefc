"""The ``funcgrasp`` command line: one subcommand per module in ``stages/``.

Every module ``stages/<name>.py`` that defines ``main`` becomes ``funcgrasp <name>`` (snake_case,
the same name as its dvc.yaml stage, params.yaml section and ``artifacts/<name>/`` folder).
Stage modules import heavy libraries inside ``main`` so ``funcgrasp --help`` stays fast.
A ``FuncGraspError`` or an ``OSError`` (unreadable file, disk full) is printed as one line on
stderr and exits with status 2. With ``FUNCGRASP_PROFILE_DIR`` set, each command records its
wall, CPU and peak memory there (``fgcore.stage_profile``).
"""

from __future__ import annotations

import functools
import importlib
import logging
import os
import pkgutil
import sys

import typer

import stages
from fgcore import experiments_cli, predict_cli, stage_profile
from fgcore.errors import FuncGraspError, os_error_line

app = typer.Typer(
    help="FuncGrasp: dense grasps on unseen objects from one annotated example. One command per DVC stage.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """FuncGrasp: dense grasps on unseen objects from one annotated example. One command per DVC stage."""
    # A callback keeps typer in multi-command mode even while only one stage is registered.


def _guard(fn):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except FuncGraspError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(code=2) from None
        except OSError as exc:  # permission denied, disk full, ...: name the file, no traceback
            typer.echo(f"error: {os_error_line(exc)}", err=True)
            raise typer.Exit(code=2) from None

    return wrapper


def _register() -> None:
    for info in sorted(pkgutil.iter_modules(stages.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"stages.{info.name}")
        fn = getattr(module, "main", None)
        if fn is None:
            continue
        doc = (module.__doc__ or "").strip().splitlines()
        app.command(info.name, help=fn.__doc__ or (doc[0] if doc else None))(_guard(fn))
    # Commands that are not DVC stages.
    app.command("predict", help=predict_cli.main.__doc__)(_guard(predict_cli.main))
    app.command("experiments", help=experiments_cli.main.__doc__)(_guard(experiments_cli.main))


def main() -> None:
    """Entry point of the ``funcgrasp`` script."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s", stream=sys.stderr)
    _register()
    if os.environ.get(stage_profile.ENV_DIR):  # benchmarks/profile_stages.py
        with stage_profile.StageProfile(sys.argv[1:]):
            app()
    else:
        app()


if __name__ == "__main__":
    main()
