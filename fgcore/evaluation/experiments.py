"""Table I across DVC experiments: the ablations and variants side by side, with intervals.

``dvc exp run -n A1-no-width -S transfer.width_from_completion=false`` (etc.) stores each
variant's ``artifacts/evaluate/metrics.json`` in an experiment commit; ``dvc.api.exp_show()``
returns them as flat rows (``{"Experiment": name, "rev": ..., "funcgrasp.executed.mug.omni.value":
..., "transfer.sim_filter": ...}``). This module turns those rows back into the nested summary of
``fgcore.evaluation.report.summarize`` (one pseudo-method ``funcgrasp@<experiment>`` per row) and
renders it with the same ``markdown_table`` as the report, plus the parameters each experiment
changed relative to the baseline row. ``funcgrasp experiments`` writes it to
``artifacts/experiments.md``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable

from fgcore.artifacts import atomic_path
from fgcore.errors import FuncGraspError
from fgcore.evaluation.report import markdown_table
from fgcore.evaluation.stats import Rate, mean_of_category_rates
from fgcore.lazy import lazy, loaded

dvc_api = lazy("dvc.api")

METHODS = ("funcgrasp", "fixed_transfer", "antipodal_cloud")


def _strip(key: str) -> str:
    """A flat exp_show key without its file prefix (``path/metrics.json:a.b`` -> ``a.b``)."""
    return key.split(":", 1)[1] if ":" in key else key


def _set(tree: dict, path: list[str], value: Any) -> None:
    for k in path[:-1]:
        tree = tree.setdefault(k, {})
    tree[path[-1]] = value


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and not (isinstance(value, float) and math.isnan(value))


def unflatten(row: dict, method: str) -> dict:
    """``{mode: {category|avg: {...}}}`` of one method from a flat exp_show row ({} if absent)."""
    out: dict = {}
    prefix = method + "."
    for key, value in row.items():
        k = _strip(str(key))
        if k.startswith(prefix) and _is_number(value):  # "!" = not available (a running or failed experiment)
            _set(out, k[len(prefix):].split("."), value)
    return out


def with_avg_intervals(tree: dict) -> dict:
    """``tree`` ({mode: {category|avg: ...}}) with each "avg" given its ``omni_ci95`` / ``best_ci95``,
    recomputed from the categories' intervals as the evaluate stage does
    (``mean_of_category_rates``): ``dvc exp show`` drops list-valued metrics, so they never arrive."""
    for per_cat in tree.values():
        avg = per_cat.get("avg")
        cats = [v for k, v in per_cat.items() if k != "avg" and isinstance(v, dict)]
        if avg is None or not cats:
            continue
        for key in ("omni", "best"):
            rates = [Rate(**{f: c[key][f] for f in ("value", "lo", "hi", "n")}) for c in cats
                     if isinstance(c.get(key), dict) and all(f in c[key] for f in ("value", "lo", "hi", "n"))]
            if f"{key}_ci95" not in avg and len(rates) == len(cats):
                m = mean_of_category_rates(rates)
                avg[f"{key}_ci95"] = [m.lo, m.hi]
    return tree


def _name(row: dict) -> str:
    name = row.get("Experiment") or row.get("rev") or "?"
    return str(name)


def _is_param(key: str, sections: Iterable[str]) -> bool:
    return any(key == s or key.startswith(s + ".") for s in sections)


CHANGED_SECTIONS = ("gripper", "augment", "render", "annotate_source", "train_pose", "train_completion", "infer_geometry", "fit_source",
                    "fit_primitives", "train_segmentation", "transfer", "evaluate", "evaluate_real", "predict", "sim")
"""The params sections whose changes the experiments table lists (``gripper`` is a top-level value)."""


def changed_params(rows: list[dict], baseline: dict, sections: Iterable[str] = CHANGED_SECTIONS) -> dict[str, dict]:
    """{experiment: {param: value}} for the params of ``sections`` that differ from ``baseline``."""
    sections = tuple(sections)
    out = {}
    for row in rows:
        diff = {}
        for key, value in row.items():
            k = _strip(str(key))
            if _is_param(k, sections) and value != baseline.get(key):
                diff[k] = value
        out[_name(row)] = diff
    return out


def _fmt(value: Any) -> str:
    """A param value as typed in ``-S`` (dvc reports 10000 as 10000.0)."""
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    text = str(value)
    return text.lower() if text in ("True", "False") else text  # as YAML spells booleans


def _is_experiment(row: dict) -> bool:
    """An experiment row of exp_show (``typ`` branch_base / branch_commit, or named), not a commit."""
    typ = row.get("typ")
    return str(typ).startswith("branch") if typ else bool(row.get("Experiment"))


def select_rows(rows: list[dict]) -> list[dict]:
    """The workspace and every experiment; commit rows are left out (the commit the experiments
    were run from is listed too; its metrics are not necessarily the workspace's)."""
    return [r for r in rows if _name(r) == "workspace" or _is_experiment(r)]


def experiments_summary(rows: list[dict], method: str = "funcgrasp") -> dict:
    """``{f"{method}@{experiment}": {mode: ...}}`` for every row that has ``method``'s metrics."""
    out = {}
    for row in rows:
        tree = unflatten(row, method)
        if tree:
            out[f"{method}@{_name(row)}"] = with_avg_intervals(tree)
    return out


def experiments_markdown(rows: list[dict], categories: tuple[str, ...], baseline_name: str | None = None) -> str:
    """The Markdown of Table I over experiments: FuncGrasp per experiment, both baselines of the
    baseline row, per evaluation mode, then the parameters each experiment changed.

    ``baseline_name``: the row the others are compared with (default: ``workspace`` if present,
    else the first row).
    """
    rows = [r for r in select_rows(rows) if unflatten(r, "funcgrasp")]
    if not rows:
        raise FuncGraspError("dvc exp show: no experiment has artifacts/evaluate/metrics.json (run `dvc repro` or `dvc exp run` first)")
    names = [_name(r) for r in rows]
    if baseline_name is None:
        baseline_name = "workspace" if "workspace" in names else names[0]
    if baseline_name not in names:
        raise FuncGraspError(f"dvc exp show: no experiment named {baseline_name!r} (have {', '.join(names)})")
    base = rows[names.index(baseline_name)]
    summary = {f"{m}@{baseline_name}": with_avg_intervals(unflatten(base, m)) for m in ("antipodal_cloud", "fixed_transfer")}
    summary = {k: v for k, v in summary.items() if v}
    summary.update(experiments_summary(rows))
    found = {mode for v in summary.values() for mode in v}
    modes = [m for m in ("executed", "canonical") if m in found] + sorted(found - {"executed", "canonical"})
    titles = {"executed": "Executed through the estimated pose, per experiment", "canonical": "Canonical frame, per experiment"}
    parts = ["# FuncGrasp experiments (simulation, true meshes)", "",
             f"One row per `dvc exp` experiment (FuncGrasp), the baselines from `{baseline_name}`. "
             "Written by `funcgrasp experiments` from `dvc exp show`.", ""]
    for mode in modes:
        parts.append(markdown_table(summary, mode, categories, titles.get(mode, mode)))
    parts += real_markdown(rows)
    diff = changed_params(rows, base)
    parts += ["### What each experiment changed", "", "| experiment | parameters (vs " + baseline_name + ") |", "|---|---|"]
    for name in names:
        text = ", ".join(f"`{k}={_fmt(v)}`" for k, v in sorted(diff[name].items()))
        parts.append(f"| {name} | {text or ('(baseline)' if name == baseline_name else 'none')} |")
    return "\n".join(parts) + "\n"


REAL_COLUMNS = (("label_precision", "label precision"), ("coverage_mean", "coverage"), ("best_grasp_hit_rate", "best near a label"),
                ("grasps_per_view", "grasps/view"), ("sim_omni", "sim omni"), ("sim_best", "sim best"),
                ("antipodal_label_precision", "antipodal precision"), ("antipodal_sim_omni", "antipodal sim omni"))
"""The real test set's headline figures (``artifacts/evaluate/metrics.json`` ``real.<half>``) shown per experiment."""


def real_markdown(rows: list[dict]) -> list[str]:
    """Lines of the real-set table over experiments (validation half, then tuning half; "-" where a
    figure was not measured, e.g. sim omni without ``evaluate_real.simulate``); [] when no row has one."""
    lines = []
    for half, title in (("val", "validation half"), ("tune", "tuning half")):
        got = [(_name(r), unflatten(r, "real").get(half)) for r in rows]
        got = [(n, v) for n, v in got if v]
        if not got:
            continue
        if not lines:
            lines = ["### Real shapes (`evaluate_real`), per experiment", ""]
        lines += [f"{title.capitalize()}:", "", "| experiment | " + " | ".join(c for _, c in REAL_COLUMNS) + " |",
                  "|---|" + "---|" * len(REAL_COLUMNS)]
        for name, v in got:
            cells = [("-" if k not in v else f"{v[k]:.0f}" if k == "grasps_per_view" else f"{100 * v[k]:.1f} %") for k, _ in REAL_COLUMNS]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def exp_rows(repo: str | None = None, rev: str | None = None) -> list[dict]:
    """``dvc.api.exp_show`` of the project: the workspace and the experiments run from ``rev``
    (a commit; default HEAD)."""
    loaded(dvc_api)  # here, before the try: a missing dvc is an ImportError, not "dvc exp show failed"
    try:
        return list(dvc_api.exp_show(repo=repo, revs=[rev] if rev else None))
    except Exception as exc:  # dvc raises its own error types; one line for the user
        raise FuncGraspError(f"dvc exp show failed: {exc}") from None


def write_experiments(out: str | Path, categories: tuple[str, ...], baseline_name: str | None = None, repo: str | None = None, rev: str | None = None) -> str:
    """Collect the experiments with ``exp_rows`` and write their Markdown table to ``out`` atomically -> the text."""
    text = experiments_markdown(exp_rows(repo, rev), categories, baseline_name)
    with atomic_path(out) as tmp:
        Path(tmp).write_text(text)
    return text
