"""fgcore.evaluation.real / real_summary: the real test set's rows, their table round trip, the
data folder's resolution and the stage's output when there is no real data."""

from __future__ import annotations

import json

import pytest

from fgcore.artifacts import read_table
from fgcore.config import from_dict
from fgcore.errors import ConfigError
from fgcore.evaluation import real
from fgcore.evaluation.real_summary import headline, report_section, rows_from_table, rows_to_table, summarize, summarize_halves
from fgcore.schemas import REAL_SCHEMA


def _scores(precision, n_pred, sim=None):
    r = {"precision": precision, "coverage": 0.25, "best_hit": True, "top10_precision": precision, "median_nearest_label_m": 0.01,
         "n_pred": n_pred, "n_success_labels": 8}
    if sim is not None:
        r |= {"sim_success": sim, "sim_best": sim > 0.5, "sim_scored": 4, "sim_reasons": {"success": int(4 * sim), "dropped_shaking": 4 - int(4 * sim)}}
    return r


def _row(obj, cat, half, precision, sim=None):
    return {"object": obj, "category": cat, "half": half, "view": f"{obj}/0", "up_axis": "z", "flex_success_rate": 0.5,
            "pose_error_deg": 3.0, "up_error_deg": 1.0, "symmetric": cat != "mug", "pose_error_cm": 0.2,
            **_scores(precision, 10, sim), "antipodal": _scores(1.0, 2, sim)}


def test_rows_survive_the_parquet_round_trip_with_and_without_simulation(tmp_path):
    from fgcore.artifacts import write_table

    for sim in (None, 0.75):
        rows = [_row("Mug_a", "mug", "val", 0.5, sim), _row("Bowl_b", "bowl", "tune", 1.0, sim)]
        write_table(rows_to_table(rows), REAL_SCHEMA, tmp_path / "rows.parquet")
        back = rows_from_table(read_table(tmp_path / "rows.parquet", REAL_SCHEMA))
        if sim:
            assert back == rows
        else:
            assert all("sim_scored" not in b and "sim_scored" not in b["antipodal"] for b in back)
        assert summarize(back) == summarize(rows)


def test_a_view_without_grasps_keeps_its_simulated_zero():
    r = _row("Mug_a", "mug", "val", None) | {"n_pred": 0, "sim_success": None, "sim_best": None, "sim_scored": 0, "sim_reasons": {}}
    back = rows_from_table(rows_to_table([r, _row("Mug_b", "mug", "val", 1.0, 1.0)]))
    assert back[0]["sim_scored"] == 0 and summarize(back)["mug"]["sim_omni"] == 0.5  # the empty view counts 0, as in Table I


def test_halves_are_summarised_apart_and_the_headline_is_flat():
    rows = [_row("Mug_a", "mug", "val", 0.5, 1.0), _row("Mug_b", "mug", "tune", 1.0, 0.0)]
    s = summarize_halves(rows)
    assert set(s) == {"val", "tune", "all"}
    assert s["val"]["all"]["label_precision"] == 0.5 and s["tune"]["all"]["label_precision"] == 1.0
    assert s["all"]["all"]["label_precision"] == 0.75 and s["all"]["mug"]["views"] == 2
    h = headline(s)
    assert h["val"]["sim_omni"] == 1.0 and h["tune"]["sim_omni"] == 0.0 and h["val"]["antipodal_label_precision"] == 1.0
    assert all(not isinstance(v, (dict, list)) for half in h.values() for v in half.values())
    text = report_section(s)
    assert text.index("Validation half") < text.index("Tuning half") and "| mug | FuncGrasp | 50.0 %" in text
    assert summarize_halves([]) == {} and "because" in report_section({}, "because")


def test_root_resolution(tmp_path, monkeypatch):
    assert real.resolve_root("")[0] is None
    with pytest.raises(ConfigError, match="evaluate_real.root: .*nowhere.*grasps/\\*.h5"):
        real.resolve_root(str(tmp_path / "nowhere"))
    (tmp_path / "grasps").mkdir()
    with pytest.raises(ConfigError):
        real.resolve_root(str(tmp_path))  # a folder without ACRONYM files
    for name in ("Mug_aaa_0.1.h5", "Mug_bbb_0.2.h5", "Bowl_ccc_0.3.h5"):
        (tmp_path / "grasps" / name).write_bytes(b"x")
    assert real.resolve_root(str(tmp_path)) == (tmp_path, "")
    assert [f.name for f in real.category_files(tmp_path, "Mug")] == ["Mug_aaa_0.1.h5", "Mug_bbb_0.2.h5"]
    assert [f.name for f in real.category_files(tmp_path, "Mug", limit=1)] == ["Mug_aaa_0.1.h5"]
    assert real.category_files(tmp_path, "Mug", split="val") == []  # neither is in params/sim_split.yaml
    monkeypatch.setattr(real, "DEFAULT_ROOT", tmp_path / "absent")
    root, why = real.resolve_root("auto")
    assert root is None and "No real data" in why
    a, b = real.fingerprint(real.category_files(tmp_path, "Mug")), real.fingerprint(real.category_files(tmp_path, "Bowl"))
    assert a != b and len(a) == 16


def test_half_of_reads_the_simulator_split():
    from fgcore.sim.calibrate import load_split

    split = load_split()
    assert real.half_of(split["val"][0], split) == "val" and real.half_of(split["tune"][0], split) == "tune"
    assert real.half_of("Mug_nothing", split) == ""


@pytest.mark.parametrize("key, value", [("split", "test"), ("views", 0), ("radius", 0.0), ("up", "sideways"), ("limit", -1)])
def test_bad_settings_are_one_line_errors_naming_the_key(key, value):
    with pytest.raises(ConfigError, match=f"evaluate_real.{key}"):
        from_dict(real.EvaluateRealConfig, {key: value}, "evaluate_real")


def test_without_real_data_the_stage_records_why_and_writes_an_empty_table(tmp_path):
    from fgcore.predict.settings import load_settings
    from fgcore.render.config import RenderConfig

    settings = load_settings(None)
    cfg = real.EvaluateRealConfig(root="")
    m = real.run_evaluate_real(settings, cfg, RenderConfig(), "mug", None, tmp_path / "mug")
    assert not m["available"] and "off" in m["why_not"] and m["views"] == 0
    assert read_table(tmp_path / "mug" / "rows.parquet", REAL_SCHEMA).num_rows == 0
    assert json.loads((tmp_path / "mug.metrics.json").read_text()) == json.loads(json.dumps(m))
    assert "off" in (tmp_path / "mug" / "report.md").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mug", "mug.metrics.json"]  # no temporary left


def test_evaluate_reads_every_category_and_says_why_one_has_none(tmp_path):
    from fgcore.artifacts import write_table
    from fgcore.config import load_base
    from fgcore.evaluation.run import real_set

    base = load_base({"base": {"categories": ["mug", "bowl", "bottle"]}})
    (tmp_path / "evaluate_real" / "mug").mkdir(parents=True)
    write_table(rows_to_table([_row("Mug_a", "mug", "val", 0.5)]), REAL_SCHEMA, tmp_path / "evaluate_real" / "mug" / "rows.parquet")
    (tmp_path / "evaluate_real" / "bowl").mkdir()
    write_table(rows_to_table([]), REAL_SCHEMA, tmp_path / "evaluate_real" / "bowl" / "rows.parquet")
    (tmp_path / "evaluate_real" / "bowl.metrics.json").write_text(json.dumps({"why_not": "No Bowl_*.h5 objects"}))
    rows, why = real_set(base, tmp_path)
    assert [r["object"] for r in rows] == ["Mug_a"]
    assert why == ["bowl: No Bowl_*.h5 objects", "bottle: not run (`dvc repro evaluate_real@bottle`)."]
