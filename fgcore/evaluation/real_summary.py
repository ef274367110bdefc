"""The real test set's figures (``evaluate_real/v1`` rows -> summaries and report tables).

Pure functions over row dicts, importable without the pipeline (the ``evaluate`` stage renders
the real-set table beside Table I with them; ``fgcore.evaluation.real`` makes the rows). A row is
one view of a real object: ``label_scores`` fields of FuncGrasp's grasps, optionally the
simulated ones (``sim_success``, ``sim_scored``, ``sim_best``, ``sim_reasons``), and under
``antipodal`` the same for the antipodal baseline on that view.
"""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa

from fgcore.evaluation.stats import binomial_rate, mean_of_rates
from fgcore.schemas import REAL_SCHEMA

HALVES = ("tune", "val")
"""The halves of params/sim_split.yaml: settings are tuned on ``tune`` and reported on ``val``."""


def method_summary(rs: list[dict]) -> dict:
    """One method's figures over rows (each: label_scores + optional sim_scores fields)."""
    scored = [r for r in rs if r["precision"] is not None]
    n_pred = sum(r["n_pred"] for r in scored)
    out = {
        "views": len(rs), "views_without_grasps": sum(r["n_pred"] == 0 for r in rs),
        "label_precision": (sum(r["precision"] * r["n_pred"] for r in scored) / n_pred) if n_pred else None,
        "coverage_mean": float(np.mean([r["coverage"] for r in rs if r["coverage"] is not None])) if rs else None,
        "best_grasp_hit_rate": float(np.mean([r["best_hit"] for r in scored])) if scored else None,
        "top10_precision_mean": float(np.mean([r["top10_precision"] for r in scored])) if scored else None,
        "grasps_per_view": float(np.mean([r["n_pred"] for r in rs])) if rs else 0.0,
    }
    if rs and "sim_scored" in rs[0]:
        # omni as Table I: mean over views of the per-view success of the scored sample (a view
        # without grasps counts 0); best: success of the top-ranked grasp over views
        succ = np.array([round(r["sim_success"] * r["sim_scored"]) if r["sim_scored"] else 0 for r in rs])
        n = np.array([max(r["sim_scored"], 1) for r in rs])
        omni = mean_of_rates(succ, n, empty_as_zero=True)
        best = binomial_rate(sum(bool(r["sim_best"]) for r in rs), len(rs))
        out |= {"sim_omni": omni.value, "sim_omni_ci": [omni.lo, omni.hi],
                "sim_best": best.value, "sim_best_ci": [best.lo, best.hi], "sim_scored": int(sum(r["sim_scored"] for r in rs))}
    return out


def summarize(rows: list[dict]) -> dict:
    """Per category and overall, FuncGrasp and the antipodal baseline: grasp-weighted label
    precision (all predictions pooled), mean coverage, best-grasp hit rate, views without grasps,
    and with the simulator: omni and best-grasp success with 95 % intervals (over views)."""
    out = {}
    for cat in sorted({r["category"] for r in rows}) + ["all"]:
        rs = [r for r in rows if cat == "all" or r["category"] == cat]
        out[cat] = method_summary(rs) | {
            "pose_error_deg_median": float(np.median([r["up_error_deg" if r["symmetric"] else "pose_error_deg"] for r in rs])) if rs else None,
            "up_error_deg_median": float(np.median([r["up_error_deg"] for r in rs])) if rs else None,
            "flex_success_rate_mean": float(np.mean([r["flex_success_rate"] for r in rs])) if rs else None,
            "antipodal": method_summary([r["antipodal"] for r in rs]),
        }
    return out


def markdown(summary: dict) -> str:
    """The report table: per category and overall, FuncGrasp and the antipodal baseline (label
    precision, coverage, best grasp near a label; simulated omni [95 %] and best-grasp success;
    grasps per view)."""
    def pct(v):
        return "-" if v is None else f"{100 * v:.1f} %"

    lines = ["| category | method | label precision | coverage | best near a label | sim omni [95 %] | sim best | grasps/view |",
             "|---|---|---|---|---|---|---|---|"]
    for cat, s in summary.items():
        for name, m in (("FuncGrasp", s), ("antipodal sampler", s["antipodal"])):
            ci = m.get("sim_omni_ci")
            omni = pct(m.get("sim_omni")) + (f" [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]" if ci else "")
            lines.append(f"| {cat} | {name} | {pct(m['label_precision'])} | {pct(m['coverage_mean'])} | {pct(m['best_grasp_hit_rate'])} "
                         f"| {omni} | {pct(m.get('sim_best'))} | {m['grasps_per_view']:.0f} |")
    return "\n".join(lines) + "\n"


def rows_to_table(rows: list[dict]) -> pa.Table:
    """Row dicts (``score_object``'s, with ``half``) -> an ``evaluate_real/v1`` table: the
    baseline's fields flattened with an ``antipodal_`` prefix, ``sim_reasons`` as JSON, fields a
    row lacks (no simulation) null."""
    cols: dict[str, list] = {f.name: [] for f in REAL_SCHEMA}
    for r in rows:
        flat = {k: v for k, v in r.items() if k != "antipodal"}
        flat |= {f"antipodal_{k}": v for k, v in r.get("antipodal", {}).items()}
        for key in ("sim_reasons", "antipodal_sim_reasons"):
            if key in flat:
                flat[key] = json.dumps(flat[key], sort_keys=True)
        for name in cols:
            cols[name].append(flat.get(name))
    return pa.table(cols, schema=REAL_SCHEMA)


def rows_from_table(table: pa.Table) -> list[dict]:
    """The inverse of ``rows_to_table``: a method whose ``sim_scored`` is null (not simulated)
    gets no ``sim_*`` keys, as ``summarize`` expects."""
    out = []
    for flat in table.to_pylist():
        row = {k: v for k, v in flat.items() if not k.startswith("antipodal_")}
        row["antipodal"] = {k[len("antipodal_"):]: v for k, v in flat.items() if k.startswith("antipodal_")}
        for d in (row, row["antipodal"]):
            if d["sim_scored"] is None:
                for k in [k for k in d if k.startswith("sim_")]:
                    del d[k]
            elif d["sim_reasons"] is not None:
                d["sim_reasons"] = json.loads(d["sim_reasons"])
        out.append(row)
    return out


def summarize_halves(rows: list[dict]) -> dict:
    """``{half: summarize(rows of that half)}`` for each half of ``HALVES`` with rows, and
    ``all`` over every row."""
    out = {h: summarize([r for r in rows if r["half"] == h]) for h in HALVES if any(r["half"] == h for r in rows)}
    return out | {"all": summarize(rows)} if rows else {}


HEADLINE = ("label_precision", "coverage_mean", "best_grasp_hit_rate", "grasps_per_view", "sim_omni", "sim_best")
"""The figures of a half that ``headline`` keeps, for FuncGrasp and (prefixed ``antipodal_``) the baseline."""


def headline(summary: dict) -> dict:
    """``summarize_halves``' output -> ``{half: {figure: value}}`` over all categories, the
    ``HEADLINE`` figures only (those it has): a few columns per half for ``dvc exp show``."""
    out = {}
    for half, s in summary.items():
        a = s["all"]
        out[half] = {k: a[k] for k in HEADLINE if k in a} | {f"antipodal_{k}": a["antipodal"][k] for k in HEADLINE if k in a["antipodal"]}
    return out


def report_section(summary: dict, unavailable: str = "") -> str:
    """The report's real-set section: a table per half (validation first, the figure to report),
    or one line saying why there is none."""
    lines = ["### Real shapes: real ACRONYM objects, FleX labels and the true meshes (`evaluate_real`)", ""]
    if not summary:
        return "\n".join(lines + [unavailable or "Not run.", ""])
    names = {"val": "Validation half (never tuned on)", "tune": "Tuning half (settings were chosen on it)", "all": "All objects"}
    for half in ("val", "tune", "all"):
        if half in summary:
            lines += [f"{names[half]}:", "", markdown(summary[half])]
    lines.append("Label precision: share of the predicted grasps within the radius of a successful FleX label (pooled); "
                 "coverage: share of the successful labels with a prediction that close (mean over views); sim: on the "
                 "true mesh through the estimated pose, 95 % intervals over views.")
    return "\n".join(lines) + "\n"
