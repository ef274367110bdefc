"""fgcore.stage_profile: stage names, the per-command record, and py-spy summaries (known answers)."""

from __future__ import annotations

import json
import time

import pytest

from fgcore.stage_profile import StageProfile, stage_name, top_functions


def test_stage_name_is_the_dvc_stage_name():
    assert stage_name(["annotate_source", "--category", "mug"]) == "annotate_source@mug"
    assert stage_name(["render", "--params", "p.yaml"]) == "render"
    assert stage_name([]) == "funcgrasp"


def test_record_has_wall_cpu_memory_and_the_exit_code(tmp_path):
    with pytest.raises(SystemExit):
        with StageProfile(["transfer", "--category", "bowl"], tmp_path, sample=False):
            # work for >= 50 ms of CPU: os.times() counts in clock ticks (10 ms), and a fixed loop
            # finished within one tick on a fast machine (cpu 0.0 in 8 ms of wall, 18 Dec 2026)
            start = time.process_time()
            while time.process_time() - start < 0.05:
                sum(i * i for i in range(10_000))
            raise SystemExit(3)
    rec = json.loads((tmp_path / "transfer@bowl.json").read_text())
    assert rec["stage"] == "transfer@bowl" and rec["exit_code"] == 3 and rec["sampler"] is None
    assert rec["wall_s"] > 0 and rec["cpu_user_s"] + rec["cpu_system_s"] > 0 and rec["peak_rss_mb"] > 10


def test_top_functions_self_and_inclusive_shares(tmp_path):
    raw = tmp_path / "s.txt"
    raw.write_text('process 1:"python x";main (fgcore/cli.py:9);f (fgcore/a.py:1);g (fgcore/b.py:2) 6\n'
                   "main (fgcore/cli.py:9);f (fgcore/a.py:1) 2\n"
                   "main (fgcore/cli.py:9);g (fgcore/b.py:2);g (fgcore/b.py:2);h (numpy/x.py:3) 2\n"
                   "garbage\n")
    top = top_functions(raw)
    assert top["samples"] == 10
    assert dict(map(tuple, top["self"])) == {"g (fgcore/b.py:2)": 0.6, "f (fgcore/a.py:1)": 0.2, "h (numpy/x.py:3)": 0.2}
    incl = dict(map(tuple, top["inclusive"]))  # project functions only, the CLI wrapper left out
    assert incl == {"g (fgcore/b.py:2)": 0.8, "f (fgcore/a.py:1)": 0.8}  # recursion counted once
