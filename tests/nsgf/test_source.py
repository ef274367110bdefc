"""The fit_source stage wiring on a tiny cylinder source (geometry: mesh, small network)."""

import json
from collections import namedtuple

import numpy as np
import pytest
import yaml

from fgcore.artifacts import beside
from fgcore.config import BaseConfig, from_dict
from fgcore.errors import FuncGraspError
from fgcore.grasps import make_grasps_table, read_grasps, write_grasps
from fgcore.nsgf.fields import CylinderField
from fgcore.nsgf.source import FitSourceConfig, fit_source, split_grasps

from .conftest import H_CYL, R_CYL

TINY = {
    "geometry": "mesh",
    "mesh_field_resolution": 24,
    "model": {"trunk_layers": 3, "trunk_hidden": 32, "trunk_out": 32, "head_layers": 2, "head_hidden": 16},
    "targets": {"n_surface": 1500},
    "fit": {"iterations": 15, "lr": 0.001, "points_per_iteration": 256},
    "infer": {"n_points": 800},
    "sim_grasps": 5,
    "sim_label_grasps": 4,
    "plot_grasps": 20,
    "scene_grasps": 20,
}
Result = namedtuple("Result", "success reason")


def test_split_is_seeded_and_sized():
    a = split_grasps(100, 0.2, np.random.default_rng(0))
    assert a.sum() == 20 and np.array_equal(a, split_grasps(100, 0.2, np.random.default_rng(0)))
    assert split_grasps(2, 0.01, np.random.default_rng(0)).sum() == 1


def test_fit_source_metrics_and_simulation_hook(cylinder):
    mesh, T, w, s = cylinder
    cfg = from_dict(FitSourceConfig, TINY, "fit_source")
    calls = []

    def trial_fn(m, TT, ww):
        calls.append(len(TT))
        # a fake "simulator": succeed where the left contact is in the lower half
        from fgcore import gripper

        c = gripper.contacts(TT, np.full(len(TT), 0.06) if ww is None else ww)
        return [Result(bool(z < 0), "success" if z < 0 else "slipped") for z in c[:, 0, 2]]

    fit = fit_source(mesh, T, w, s, CylinderField(R_CYL, H_CYL), cfg, BaseConfig(threads=1), "mug", trial_fn=trial_fn, progress=False)
    m = fit.metrics
    assert m["n_heldout_grasps"] == 60 and m["labels_success_rate"] == pytest.approx(s.mean())
    for k in ("heldout_validity_accuracy", "heldout_validity_auc", "heldout_grasp_auc", "train_approach_error_deg_median", "infer_n_grasps"):
        assert k in m
    if fit.grasps.num_rows:
        assert calls == [min(5, fit.grasps.num_rows), 4]
        judged = [v for v in fit.grasps.column("success").to_pylist() if v is not None]
        assert len(judged) == calls[0] and m["sim_success_rate"] == pytest.approx(np.mean(judged))
    assert m["labels_sim_n_grasps"] == 4 and 0 <= m["labels_sim_agreement"] <= 1


def test_fit_source_start_filter_drops_and_reranks(cylinder):
    mesh, T, w, s = cylinder
    trained = TINY | {"fit": {"iterations": 100, "lr": 0.002, "points_per_iteration": 256}}  # enough to have valid grasps
    cfg = from_dict(FitSourceConfig, trained, "fit_source")
    plain = fit_source(mesh, T, w, s, CylinderField(R_CYL, H_CYL), cfg, BaseConfig(threads=1), "mug", progress=False)
    seen = []

    def free_fn(m, TT, ww):  # a fake start test: the hand may not start with its origin at x > 0
        seen.append(ww)
        return TT[:, 0, 3] <= 0

    fit = fit_source(mesh, T, w, s, CylinderField(R_CYL, H_CYL), cfg, BaseConfig(threads=1), "mug", free_fn=free_fn, progress=False)
    n0 = plain.grasps.num_rows
    assert n0 > 10 and seen == [None]  # fully open start by default
    from fgcore.grasps import poses_and_widths

    T0, _ = poses_and_widths(plain.grasps)
    T1, _ = poses_and_widths(fit.grasps)
    assert np.allclose(T1, T0[T0[:, 0, 3] <= 0])  # the same grasps, order kept
    assert fit.metrics["infer_n_collision_sim"] == n0 - len(T1) > 0 and fit.metrics["infer_n_grasps"] == len(T1)
    assert fit.grasps.column("rank").to_pylist() == list(range(len(T1)))
    assert fit.grasps.column("grasp_id").to_pylist() == list(range(len(T1)))
    off = from_dict(FitSourceConfig, trained | {"sim_start_filter": False}, "fit_source")
    assert fit_source(mesh, T, w, s, CylinderField(R_CYL, H_CYL), off, BaseConfig(threads=1), "mug", free_fn=free_fn, progress=False).grasps.num_rows == n0


def test_fit_source_rejects_all_failed_labels(cylinder):
    mesh, T, w, s = cylinder
    cfg = from_dict(FitSourceConfig, TINY, "fit_source")
    with pytest.raises(FuncGraspError, match="no successful grasp"):
        fit_source(mesh, T, w, np.zeros_like(s), CylinderField(R_CYL, H_CYL), cfg, BaseConfig(threads=1), "mug")


def _stage(tmp_path, src, out):
    """Run ``funcgrasp fit_source`` in-process (the CLI's own error guard included)."""
    import typer
    from typer.testing import CliRunner

    from fgcore.cli import _guard
    from stages.fit_source import main

    params = {"base": {"seed": 0, "threads": 1, "categories": ["mug"]}, "fit_source": TINY}
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    app = typer.Typer()
    app.command("fit_source")(_guard(main))
    app.command("noop")(lambda: None)  # two commands: keep the subcommand name on the command line
    args = ["fit_source", "--category", "mug", "--params", str(tmp_path / "params.yaml"), "--source", str(src), "--out", str(out), "--no-simulate"]
    r = CliRunner().invoke(app, args)
    return namedtuple("Run", "returncode stderr")(r.exit_code, (r.stderr if r.stderr_bytes is not None else "") + r.output)


def test_stage_writes_deterministic_artifacts_and_fails_cleanly(tmp_path, cylinder):
    mesh, T, w, s = cylinder
    src = tmp_path / "src" / "mug"
    src.mkdir(parents=True)
    write_grasps(make_grasps_table(T, w, object_id="cyl", origin="antipodal_sim", success=s.tolist()), src / "source_grasps.parquet")
    mesh.export(src / "mesh.ply")
    r1 = _stage(tmp_path, tmp_path / "src", tmp_path / "out1")
    assert r1.returncode == 0, r1.stderr[-2000:]
    r2 = _stage(tmp_path, tmp_path / "src", tmp_path / "out2")
    assert r2.returncode == 0, r2.stderr[-2000:]
    names = ["nsgf.pt", "field.npz", "grasps.parquet", "field.png", "field.mcap"]
    for n in names:
        assert (tmp_path / "out1" / "mug" / n).is_file(), n
    for n in ["nsgf.pt", "field.npz", "grasps.parquet", "field.mcap"]:
        assert (tmp_path / "out1" / "mug" / n).read_bytes() == (tmp_path / "out2" / "mug" / n).read_bytes(), n
    # metrics and the loss curve are kept beside the folder, where dvc.yaml declares them
    h1, h2 = beside(tmp_path / "out1" / "mug", "history.csv"), beside(tmp_path / "out2" / "mug", "history.csv")
    assert h1.read_bytes() == h2.read_bytes() and h1.read_text().startswith("iteration,")
    m = json.loads(beside(tmp_path / "out1" / "mug", "metrics.json").read_text())
    assert m["iterations"] == 15 and "sim_success_rate" not in m
    from fgcore.geometry.field import ShapeField

    f = ShapeField.load(tmp_path / "out1" / "mug" / "field.npz")
    # the saved mesh field puts occupancy 0.5 on the cylinder's side surface (to within a voxel)
    import torch

    side = torch.tensor([[R_CYL - 0.006, 0, 0], [R_CYL + 0.006, 0, 0]])
    occ = f.occupancy(side)
    assert occ[0] > 0.5 > occ[1]
    g = read_grasps(tmp_path / "out1" / "mug" / "grasps.parquet")
    assert g.num_rows == m["infer_n_grasps"]
    # bad input: labels without any success -> one-line error, exit 2, no output folder
    write_grasps(make_grasps_table(T, w, object_id="cyl", origin="antipodal_sim", success=[False] * len(T)), src / "source_grasps.parquet")
    r3 = _stage(tmp_path, tmp_path / "src", tmp_path / "out3")
    assert r3.returncode == 2 and "no successful grasp" in r3.stderr and not (tmp_path / "out3" / "mug").exists()
    (src / "source_grasps.parquet").unlink()
    r4 = _stage(tmp_path, tmp_path / "src", tmp_path / "out4")
    assert r4.returncode == 2 and "source_grasps.parquet" in r4.stderr.strip().splitlines()[-1]


def test_completion_geometry_wiring(tmp_path, cylinder):
    """geometry: completion reads a train_completion model.pt and builds ShapeField.from_mesh
    (an untrained CompletionNet here: this checks the interface, not the completion quality)."""
    import torch

    from fgcore.geometry.completion import CompletionNet
    from fgcore.geometry.config import TrainCompletionConfig
    from fgcore.geometry.train import save_model
    from fgcore.nsgf.source import geometry_field_for

    mesh = cylinder[0]
    save_model(tmp_path / "model.pt", CompletionNet(), "completion", "mug", {}, TrainCompletionConfig())
    f = geometry_field_for(mesh, FitSourceConfig(), BaseConfig(threads=1), "mug", tmp_path / "model.pt")
    p = torch.zeros(4, 3)
    assert f.features(p).shape == (4, 16) and f.occupancy(p).shape == (4,) and f.confidence(p).shape == (4,)
    with pytest.raises(FuncGraspError, match="feature_dim"):
        geometry_field_for(mesh, from_dict(FitSourceConfig, {"model": {"feature_dim": 8}}, "fit_source"), BaseConfig(threads=1), "mug", tmp_path / "model.pt")
    with pytest.raises(FuncGraspError, match="train_completion"):
        geometry_field_for(mesh, FitSourceConfig(), BaseConfig(threads=1), "mug", tmp_path / "missing.pt")
