"""fgcore.stage_profile: stage names, the per-command record, and py-spy summaries (known answers)."""

from __future__ import annotations

import json

import pytest

from fgcore.stage_profile import StageProfile, stage_name, top_functions


def test_stage_name_is_the_dvc_stage_name():
    assert stage_name(["annotate_source", "--category", "mug"]) == "annotate_source@mug"
    assert stage_name(["render", "--params", "p.yaml"]) == "render"
    assert stage_name([]) == "funcgrasp"


def test_record_has_wall_cpu_memory_and_the_exit_code(tmp_path):
    with pytest.raises(SystemExit):
        with StageProfile(["transfer", "--category", "bowl"], tmp_path, sample=False):
            sum(i * i for i in range(200_000))
            raise SystemExit(3)
    rec = json.loads((tmp_path / "transfer@bowl.json").read_text())
    assert rec["stage"] == "transfer@bowl" and rec["exit_code"] == 3 and rec["sampler"] is None
    assert rec["wall_s"] > 0 and rec["cpu_user_s"] + rec["cpu_system_s"] > 0 and rec["peak_rss_mb"] > 10


def test_top_functions_self_and_inclusive_shares(tmp_path):
    raw = tmp_path / "s.txt"
    raw.write_text('process 1:"python x";main (a.py);f (a.py);g (b.py) 6\n'
                   "main (a.py);f (a.py) 2\n"
                   "main (a.py);g (b.py);g (b.py) 2\n"
                   "garbage\n")
    top = top_functions(raw)
    assert top["samples"] == 10
    assert dict(map(tuple, top["self"])) == {"g (b.py)": 0.8, "f (a.py)": 0.2}
    incl = dict(map(tuple, top["inclusive"]))
    assert incl["main (a.py)"] == 1.0 and incl["g (b.py)"] == 0.8 and incl["f (a.py)"] == 0.8  # recursion counted once
