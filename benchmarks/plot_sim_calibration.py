"""Figure of the simulator's calibration against FleX: success by opening band (validation run)
and by the fingers' clearance at the open start (tuning objects), FleX against ours.

Reads ``benchmarks/results/sim_calibration.json`` and ``sim_clearance.json``; writes
``docs/images/sim_calibration.png``. Run: ``.venv/bin/python -m benchmarks.plot_sim_calibration``.
"""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fgcore.artifacts import atomic_path

    val = json.loads((ROOT / "benchmarks/results/sim_calibration.json").read_text())
    clear = json.loads((ROOT / "benchmarks/results/sim_clearance.json").read_text())
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    bands = {b: c for b, c in val["overall"]["width_bands"].items() if c["n"] and b != "not closed"}
    x = range(len(bands))
    ax = axes[0]
    ax.plot(x, [c["flex"] / c["n"] for c in bands.values()], "o-", label="FleX (ACRONYM)")
    ax.plot(x, [c["sim"] / c["n"] for c in bands.values()], "s-", label="ours")
    ax.plot(x, [c["agree"] / c["n"] for c in bands.values()], "^--", color="grey", label="agreement")
    ax.set_xticks(list(x), [f"{b}\n(n={c['n']})" for b, c in bands.items()], fontsize=8)
    ax.set_xlabel("finger opening after closing (ours, incl. 2 x 6 mm margin)")
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.02)
    ax.set_title(f"validation: 18 objects, {val['overall']['n']:,} grasps")
    ax.legend(fontsize=8)
    order = ["0-1 mm", "1-3 mm", "3-6 mm", "6-10 mm", "10-20 mm", "20-50 mm"]
    before = clear["before_margin (shake 48, hull 0.5 mm, no margin)"]["bands"]
    after = clear["after_margin (shipped, margin 6 mm, tolerance 7 mm)"]["bands"]
    x = range(len(order))
    ax = axes[1]
    ax.plot(x, [before[b]["flex_success"] for b in order], "o-", label="FleX (ACRONYM)")
    ax.plot(x, [before[b]["sim_success"] for b in order], "s:", label="ours, no margin")
    ax.plot(x, [after[b]["sim_success"] for b in order], "s-", label="ours, 6 mm margin (shipped)")
    ax.set_xticks(list(x), [f"{b}\n(n={before[b]['n']})" for b in order], fontsize=8)
    ax.set_xlabel("clearance of the open fingers at the start")
    ax.set_ylim(0, 1.02)
    ax.set_title("tuning: 31 objects, first 100 grasps each")
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = ROOT / "docs/images/sim_calibration.png"
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    print(out)


if __name__ == "__main__":
    main()
