"""Aggregate per-grasp verdicts into the paper's Table I: metrics.json, Markdown, plots data.

Input: an ``evaluation/v1`` table (``fgcore.evaluation.protocol``). Per method, mode and
category: s_omni (mean over objects of the scored success rate; objects with no valid grasp count
as 0), the mean number of valid grasps per object, and s_best (share of objects whose rank-0 grasp
succeeds; no grasp = failure), each with a 95% interval. "avg" is the plain mean over categories,
as in the paper, with its interval in ``omni_ci95`` / ``best_ci95``
(``fgcore.evaluation.stats.mean_of_category_rates``).
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from fgcore.evaluation.stats import Rate, binomial_rate, mean_of_category_rates, mean_of_rates

METHOD_LABELS = {
    "funcgrasp": "FuncGrasp (ours)",
    "fixed_transfer": "Fixed-set transfer (TransGrasp-style, no field)",
    "antipodal_cloud": "Antipodal sampler on the partial cloud",
}


def per_object(table: pa.Table) -> list[dict]:
    """One record per (method, mode, category, view): scored, successes, n_valid, best success."""
    cols = {name: table.column(name).to_pylist() for name in ("method", "mode", "category", "view_id", "rank", "success", "n_valid")}
    groups: dict[tuple, dict] = {}
    for i in range(table.num_rows):
        key = (cols["method"][i], cols["mode"][i], cols["category"][i], cols["view_id"][i])
        g = groups.setdefault(key, {"scored": 0, "success": 0, "n_valid": cols["n_valid"][i], "best": False})
        if cols["rank"][i] is None and cols["n_valid"][i] == 0:
            continue  # the marker row of an object without any grasp
        g["scored"] += 1
        g["success"] += int(bool(cols["success"][i]))
        if cols["rank"][i] == 0:
            g["best"] = bool(cols["success"][i])
    return [dict(zip(("method", "mode", "category", "view_id"), k)) | v for k, v in sorted(groups.items())]


def summarize(table: pa.Table, categories: tuple[str, ...]) -> dict:
    """{method: {mode: {category|avg: {omni, best, grasps_per_object, objects}}}} (rates as dicts)."""
    records = per_object(table)
    out: dict = {}
    for method in sorted({r["method"] for r in records}):
        out[method] = {}
        for mode in sorted({r["mode"] for r in records if r["method"] == method}):
            per_cat = {}
            for cat in categories:
                rs = [r for r in records if r["method"] == method and r["mode"] == mode and r["category"] == cat]
                if not rs:
                    continue
                omni = mean_of_rates(np.array([r["success"] for r in rs]), np.array([r["scored"] for r in rs]), empty_as_zero=True)
                best = binomial_rate(sum(r["best"] for r in rs), len(rs))
                per_cat[cat] = {
                    "omni": omni.as_dict(),
                    "best": best.as_dict(),
                    "grasps_per_object": float(np.mean([r["n_valid"] for r in rs])),
                    "objects": len(rs),
                    "scored_grasps": int(sum(r["scored"] for r in rs)),
                }
            if per_cat:
                omni = mean_of_category_rates([Rate(**v["omni"]) for v in per_cat.values()])
                best = mean_of_category_rates([Rate(**v["best"]) for v in per_cat.values()])
                per_cat["avg"] = {
                    "omni": omni.value,
                    "omni_ci95": [omni.lo, omni.hi],
                    "best": best.value,
                    "best_ci95": [best.lo, best.hi],
                    "grasps_per_object": float(np.mean([v["grasps_per_object"] for v in per_cat.values()])),
                }
            out[method][mode] = per_cat
    return out


def _pct(rate: dict) -> str:
    if rate["value"] is None or not np.isfinite(rate["value"]):
        return "n/a"
    return f"{100 * rate['value']:.1f}% [{100 * rate['lo']:.0f}, {100 * rate['hi']:.0f}]"


def _avg_rate(avg: dict, key: str) -> dict:
    """An "avg" entry's rate ``key`` (omni or best) in the shape ``_pct`` reads."""
    lo, hi = avg.get(f"{key}_ci95", (float("nan"), float("nan")))
    return {"value": avg[key], "lo": lo, "hi": hi}


def separation_lines(summary: dict, mode: str, method: str = "funcgrasp") -> list[str]:
    """One sentence per other method: does ``method``'s average omni interval lie above, below, or
    overlap the other's (in ``mode``)? Empty when ``method`` has no average in that mode."""
    ours = summary.get(method, {}).get(mode, {}).get("avg")
    if not ours or "omni_ci95" not in ours:
        return []
    lo, hi = ours["omni_ci95"]
    out = []
    for other, modes in summary.items():
        theirs = modes.get(mode, {}).get("avg")
        if other == method or not theirs or "omni_ci95" not in theirs:
            continue
        olo, ohi = theirs["omni_ci95"]
        verdict = "above, intervals apart" if lo > ohi else "below, intervals apart" if hi < olo else "intervals overlap"
        out.append(f"Average omni, {METHOD_LABELS.get(method, method)} [{100 * lo:.1f}, {100 * hi:.1f}] vs "
                   f"{METHOD_LABELS.get(other.split('@')[0], other)} [{100 * olo:.1f}, {100 * ohi:.1f}]: {verdict}.")
    return out


def markdown_table(summary: dict, mode: str, categories: tuple[str, ...], title: str) -> str:
    """The paper's Table I layout for one evaluation mode, with 95% intervals in brackets."""
    head = ["method"] + [f"omni {c}" for c in categories] + ["omni avg"] + [f"best {c}" for c in categories] + ["best avg"]
    lines = [f"### {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for method, modes in summary.items():
        if mode not in modes:
            continue
        row = modes[mode]
        cells = [METHOD_LABELS.get(method.split("@")[0], method) + (f" ({method.split('@')[1]})" if "@" in method else "")]
        for c in categories:
            cells.append(f"{_pct(row[c]['omni'])} ({row[c]['grasps_per_object']:.0f})" if c in row else "-")
        cells.append(f"{_pct(_avg_rate(row['avg'], 'omni'))} ({row['avg']['grasps_per_object']:.0f})" if "avg" in row else "-")
        for c in categories:
            cells.append(_pct(row[c]["best"]) if c in row else "-")
        cells.append(_pct(_avg_rate(row["avg"], "best")) if "avg" in row else "-")
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Omni-grasp: success over valid grasps, mean over objects (grasps per object in parentheses); "
              "best-grasp: success of the top-ranked grasp over objects. 95% intervals in brackets "
              "(the average's: root-sum-square of the categories' half-widths over their number)."]
    sep = separation_lines(summary, mode)
    if sep:
        lines += [""] + sep
    return "\n".join(lines) + "\n"
