"""``funcgrasp predict``: observation plumbing, bad inputs, and the whole pipeline on an unseen object.

The end-to-end tests train a tiny bundle (every upstream stage with tiny params, mug only) into a
temporary folder, render a procedural mug from a seed the dataset never uses standing on a table,
run predict from files (with and without a mask) and from an MCAP recording, and check in the
simulator on the *true* mesh that the best grasp holds.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from fgcore.errors import FuncGraspError
from fgcore.predict_demo import DEMO_TABLE, HEIGHT, K_DEMO, WIDTH, demo_scene
from fgcore.predict import Bundle, Observation, PredictConfig, load_T_world_cam, load_settings, observe
from fgcore.render.raycast import table_depth
from fgcore.transforms import invert

ROOT = Path(__file__).resolve().parents[1]
W, H, K = WIDTH, HEIGHT, K_DEMO


# --------------------------------------------------------------------------------------------
# A scene: a procedural mug (seed outside the dataset's) on a table, ray cast with open3d
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def scene():
    """(mesh canonical, T_world_obj, T_world_cam, depth, mask) of an unseen procedural mug on a table."""
    sc = demo_scene("mug")
    return sc.mesh, sc.T_world_obj, sc.T_world_cam, sc.depth, sc.mask


def write_files(tmp: Path, depth, mask=None, T_world_cam=None, K=K, w=W, h=H, png=False) -> dict:
    """Write the observation files the CLI reads; returns their paths."""
    tmp.mkdir(parents=True, exist_ok=True)
    out = {}
    if png:
        out["depth"] = tmp / "depth.png"
        Image.fromarray(np.round(depth * 1000).astype(np.uint16)).save(out["depth"])
    else:
        out["depth"] = tmp / "depth.npy"
        np.save(out["depth"], depth)
    out["intrinsics"] = tmp / "intrinsics.json"
    out["intrinsics"].write_text(json.dumps({"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "width": w, "height": h}))
    if mask is not None:
        out["mask"] = tmp / "mask.png"
        Image.fromarray(np.where(mask, 255, 0).astype(np.uint8)).save(out["mask"])
    if T_world_cam is not None:
        out["T_world_cam"] = tmp / "T_world_cam.json"
        out["T_world_cam"].write_text(json.dumps(np.asarray(T_world_cam).tolist()))
    return out


# --------------------------------------------------------------------------------------------
# Observation -> View (no trained models needed)
# --------------------------------------------------------------------------------------------


def test_observe_files_with_mask_and_pose_round_trips(scene, tmp_path):
    mesh, T_wo, T_wc, depth, mask = scene
    f = write_files(tmp_path, depth, mask, T_wc)
    ov = observe(Observation(**f), PredictConfig())
    assert ov.mask_source == "given" and ov.world_source == "given"
    np.testing.assert_array_equal(ov.view.mask, mask)
    np.testing.assert_allclose(ov.view.T_world_cam, T_wc, atol=1e-12)
    np.testing.assert_array_equal(ov.view.depth, depth)


def test_observe_segments_and_finds_the_table(scene, tmp_path):
    """Without a mask or pose: the segmented mask matches the truth, the table is z = 0 and the
    object's top is at its true height above it."""
    mesh, T_wo, T_wc, depth, mask = scene
    f = write_files(tmp_path, depth, png=True)  # 16-bit mm PNG this time
    ov = observe(Observation(**f), PredictConfig())
    assert ov.mask_source == "segmented" and ov.world_source == "table_plane"
    iou = (ov.view.mask & mask).sum() / (ov.view.mask | mask).sum()
    assert iou > 0.85
    pts = ov.view.partial_cloud("world")
    assert pts[:, 2].min() > -0.005
    assert pts[:, 2].max() == pytest.approx(mesh.extents[2], abs=0.008)
    # the estimated world's up axis is the true one
    up_est = invert(ov.view.T_world_cam)[:3, :3] @ [0, 0, 1.0]
    up_true = invert(T_wc)[:3, :3] @ [0, 0, 1.0]
    assert up_est @ up_true > 0.999


def test_observe_mask_without_pose_fits_the_table_outside_the_mask(scene, tmp_path):
    mesh, T_wo, T_wc, depth, mask = scene
    ov = observe(Observation(**write_files(tmp_path, depth, mask)), PredictConfig())
    assert ov.mask_source == "given" and ov.world_source == "table_plane"
    table_pts = ov.view.partial_cloud("world")
    assert table_pts[:, 2].max() == pytest.approx(mesh.extents[2], abs=0.008)


def test_observe_mcap_recording(scene, tmp_path):
    """From a recording without a mask topic: segmentation; the /tf camera pose is used."""
    from fgcore.views import View, write_views

    mesh, T_wo, T_wc, depth, mask = scene
    views = [View("a", depth * 0 + 0.0 + (depth > 0) * 0.9, K, T_wc), View("b", depth, K, T_wc)]
    path = tmp_path / "rec.mcap"
    write_views(path, views)
    ov = observe(Observation(mcap=path, view_index=1), PredictConfig())
    assert ov.view.view_id == "b" and ov.mask_source == "segmented" and ov.world_source == "recording"
    np.testing.assert_allclose(ov.view.T_world_cam, T_wc, atol=1e-9)
    ov2 = observe(Observation(mcap=path, log_time_ns=100_000_000), PredictConfig())
    assert ov2.view.view_id == "b"


def test_observe_mcap_with_lens_distortion_equals_the_files_with_D(scene, tmp_path):
    """A CameraCalibration's D (plumb_bob) is read with the recording and undistorts the depth
    exactly as the intrinsics JSON's D does for the same frame from files."""
    from fgcore.views import View, read_views, write_views

    mesh, T_wo, T_wc, depth, mask = scene
    D = (-0.12, 0.03, 0.0004, -0.0003, 0.0)
    path = tmp_path / "rec.mcap"
    write_views(path, [View("d", depth, K, T_wc, mask=mask, D=D)])
    assert next(iter(read_views(path))).D == D
    f = write_files(tmp_path / "files", depth, mask, T_wc)
    intr = json.loads(f["intrinsics"].read_text())
    f["intrinsics"].write_text(json.dumps({**intr, "D": list(D)}))
    from_files = observe(Observation(**f), PredictConfig())
    from_mcap = observe(Observation(mcap=path), PredictConfig())
    np.testing.assert_array_equal(from_mcap.view.depth, from_files.view.depth)
    np.testing.assert_array_equal(from_mcap.view.mask, from_files.view.mask)
    assert not np.array_equal(from_files.view.depth, depth)  # the distortion did move pixels
    plain = observe(Observation(**write_files(tmp_path / "plain", depth, mask, T_wc)), PredictConfig())
    np.testing.assert_array_equal(plain.view.depth, depth)  # and without D nothing moves


def test_unsupported_distortion_model_is_one_line(scene, tmp_path):
    from types import SimpleNamespace as CameraCalibration  # the decoded message's fields

    from fgcore.views import View, read_views, write_views
    from fgcore.views.read import _Matcher

    mesh, T_wo, T_wc, depth, mask = scene
    path = tmp_path / "rec.mcap"
    write_views(path, [View("d", depth, K, T_wc)])
    m = _Matcher.__new__(_Matcher)
    m.path, m.topics = path, type("T", (), {"calib": "/camera/calibration"})()
    cal = CameraCalibration(distortion_model="equidistant", D=[0.1, 0.0, 0.0, 0.0])
    with pytest.raises(FuncGraspError, match="rec.mcap: /camera/calibration has distortion_model 'equidistant'"):
        m._distortion(cal)
    assert m._distortion(CameraCalibration(distortion_model="plumb_bob", D=[0.0] * 5)) == ()
    assert next(iter(read_views(path))).D == ()
    with pytest.raises(FuncGraspError, match="D must be 0, 4, 5 or 8"):
        View("x", depth, K, T_wc, D=(0.1, 0.2))


# --------------------------------------------------------------------------------------------
# Bad inputs: one line each (unit level, fast)
# --------------------------------------------------------------------------------------------


def _err(fn, *match):
    with pytest.raises(FuncGraspError) as e:
        fn()
    msg = str(e.value)
    assert "\n" not in msg
    for m in match:
        assert m in msg, msg
    return msg


def test_bad_observations(scene, tmp_path):
    mesh, T_wo, T_wc, depth, mask = scene
    cfg = PredictConfig()
    ok = write_files(tmp_path / "ok", depth, mask)
    # empty mask, mask below the minimum
    e = write_files(tmp_path / "empty", depth, np.zeros_like(mask))
    _err(lambda: observe(Observation(**e), cfg), "mask.png", "empty")
    small = np.zeros_like(mask)
    v, u = np.nonzero(mask)
    small[v[:40], u[:40]] = True
    s = write_files(tmp_path / "small", depth, small)
    _err(lambda: observe(Observation(**s), cfg), "40 pixels", "min_mask_pixels")
    # depth all zero / all NaN
    z = write_files(tmp_path / "zero", np.zeros_like(depth))
    _err(lambda: observe(Observation(**z), cfg), "depth.npy", "no valid pixel")
    n = write_files(tmp_path / "nan", np.full_like(depth, np.nan))
    _err(lambda: observe(Observation(**n), cfg), "no valid pixel")
    # no object on the table: the table alone
    d_empty = table_depth(K, W, H, T_wc, DEMO_TABLE)
    t = write_files(tmp_path / "table", d_empty)
    _err(lambda: observe(Observation(**t), cfg), "no object found")
    # images of different sizes: mask vs depth
    m2 = write_files(tmp_path / "size", depth, mask[:-10])
    _err(lambda: observe(Observation(**m2), cfg), "mask.png", "but depth is")
    # intrinsics that do not match the depth image
    bad_k = write_files(tmp_path / "intr", depth, w=W + 16)
    _err(lambda: observe(Observation(**bad_k), cfg), "intrinsics.json", "does not match")
    # T_world_cam not rigid / not 4x4
    (tmp_path / "T.json").write_text(json.dumps((2 * np.eye(4)).tolist()))
    _err(lambda: load_T_world_cam(tmp_path / "T.json"), "T.json", "rigid")
    (tmp_path / "T3.json").write_text(json.dumps(np.eye(3).tolist()))
    _err(lambda: load_T_world_cam(tmp_path / "T3.json"), "4x4")
    # sources: none, both, depth without intrinsics, missing file
    _err(lambda: observe(Observation(), cfg), "--depth", "--mcap")
    _err(lambda: observe(Observation(depth=ok["depth"], mcap=tmp_path / "x.mcap"), cfg), "not both")
    _err(lambda: observe(Observation(depth=ok["depth"]), cfg), "--intrinsics")
    _err(lambda: observe(Observation(depth=tmp_path / "nope.npy", intrinsics=ok["intrinsics"]), cfg), "nope.npy", "not found")
    _err(lambda: observe(Observation(mcap=tmp_path / "nope.mcap"), cfg), "nope.mcap", "not found")


def test_bad_recording_choices(scene, tmp_path):
    from fgcore.views import View, write_views

    mesh, T_wo, T_wc, depth, mask = scene
    path = tmp_path / "rec.mcap"
    write_views(path, [View("a", depth, K, T_wc, mask=mask)])
    _err(lambda: observe(Observation(mcap=path, view_index=3), PredictConfig()), "rec.mcap", "view index 3", "1 view")
    _err(lambda: observe(Observation(mcap=path, topic_prefix="/kinect"), PredictConfig()), "no depth topic '/kinect/depth'")
    write_views(path, [View("a", depth, K, T_wc, mask=np.zeros_like(mask))])
    _err(lambda: observe(Observation(mcap=path), PredictConfig()), "rec.mcap", "empty")


def test_bundle_errors_name_the_file_and_target(tmp_path):
    _err(lambda: Bundle(tmp_path).require("mug"), "train_pose/mug/model.pt", "dvc repro train_pose@mug")
    (tmp_path / "train_pose" / "mug").mkdir(parents=True)
    (tmp_path / "train_pose" / "mug" / "model.pt").write_bytes(b"x")
    _err(lambda: Bundle(tmp_path).require("mug"), "train_completion/mug/model.pt", "dvc repro train_completion@mug")
    _err(lambda: Bundle(tmp_path).require("teapot"), "train_pose/teapot/model.pt")  # unknown names: predict() and the CLI


def test_settings_reject_unknown_keys(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text(yaml.safe_dump({"predict": {"check_tabel": True}}))
    _err(lambda: load_settings(p), "predict.check_tabel", "unknown key")
    s = load_settings(None)
    assert s.transfer.max_per_primitive == 5 and s.sim.protocol == "shake"


def test_predict_may_decompose_the_filters_meshes_its_own_way(tmp_path):
    """``predict.filter_decomposition_effort``: empty keeps the transfer section's, a name replaces
    it for predict only; an unknown name is a one-line error naming the key."""
    p = tmp_path / "params.yaml"
    p.write_text(yaml.safe_dump({"transfer": {"filter_decomposition_effort": "fast"}}))
    assert load_settings(p).transfer.filter_decomposition_effort == "fast"
    p.write_text(yaml.safe_dump({"transfer": {"filter_decomposition_effort": "fast"}, "predict": {"filter_decomposition_effort": "vhacd"}}))
    assert load_settings(p).transfer.filter_decomposition_effort == "vhacd"
    p.write_text(yaml.safe_dump({"predict": {"filter_decomposition_effort": "quick"}}))
    _err(lambda: load_settings(p), "predict.filter_decomposition_effort", "must be empty")


def run_cli(args: list[str]):
    """Run ``funcgrasp <args>`` in-process -> (exit code, stdout + stderr)."""
    from typer.testing import CliRunner

    from fgcore import cli

    cli._register() if not cli.app.registered_commands else None
    res = CliRunner().invoke(cli.app, args)
    return res.exit_code, res.output


def test_cli_bad_inputs_exit_2_with_one_line(scene, tmp_path):
    mesh, T_wo, T_wc, depth, mask = scene
    f = write_files(tmp_path, depth, np.zeros_like(mask))
    base = ["predict", "--out", str(tmp_path / "out"), "--params", str(ROOT / "params.yaml")]
    cases = [
        (["--category", "teapot", "--depth", str(f["depth"]), "--intrinsics", str(f["intrinsics"])], "unknown category"),
        (["--category", "mug", "--depth", str(f["depth"]), "--intrinsics", str(f["intrinsics"]), "--bundle", str(tmp_path / "nobundle")],
         "bundle folder not found"),
        (["--category", "mug", "--depth", str(f["depth"]), "--intrinsics", str(f["intrinsics"]), "--bundle", str(tmp_path)], "dvc repro train_pose@mug"),
    ]
    fake = tmp_path / "fake_bundle"  # all files present (contents are not read before the observation is checked)
    for path, _ in Bundle(fake).files("mug").values():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"")
    ok = write_files(tmp_path / "ok", depth, mask)
    small = write_files(tmp_path / "small", depth, mask & (np.cumsum(mask.reshape(-1)).reshape(mask.shape) <= 40))
    bad_k = write_files(tmp_path / "bad_k", depth, w=W + 16)
    cases += [
        (["--category", "mug", "--depth", str(f["depth"]), "--intrinsics", str(f["intrinsics"]), "--mask", str(f["mask"]), "--bundle", str(fake)],
         "mask is empty"),
        (["--category", "mug", "--depth", str(small["depth"]), "--intrinsics", str(small["intrinsics"]), "--mask", str(small["mask"]),
          "--bundle", str(fake)], "40 pixels"),
        (["--category", "mug", "--depth", str(bad_k["depth"]), "--intrinsics", str(bad_k["intrinsics"]), "--bundle", str(fake)],
         "does not match the depth image"),
        (["--category", "mug", "--depth", str(ok["depth"]), "--bundle", str(fake)], "--intrinsics is required"),
    ]
    for extra, msg in cases:
        code, out = run_cli(base + extra)
        assert code == 2, out
        lines = [ln for ln in out.strip().splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error:") and msg in lines[0], out
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------------------------
# End to end with a tiny trained bundle
# --------------------------------------------------------------------------------------------

TINY = {
    "base": {"seed": 0, "threads": 2, "categories": ["mug"]},
    "augment": {"n_base": {"mug": 5, "bowl": 1, "bottle": 1}, "test_fraction": 0.2, "augment": False},
    "render": {"views_per_object": 2, "test_views_per_object": 1, "width": 320, "height": 240, "fx_range": [250.0, 260.0],
               "distance_range": [0.4, 0.6], "min_mask_pixels": 150, "contact_sheet_views": 2},
    "annotate_source": {"n_grasps": 200, "plot_grasps": 20, "scene_grasps": 20},
    "train_pose": {"iterations": 300, "batch_size": 16, "width": 64, "synth": {"views_per_object": 6}},
    "train_completion": {"iterations": 150, "batch_size": 6, "channels": 8, "max_views": 60, "fine_resolution": 64,
                         "synth": {"views_per_object": 6}},
    "fit_primitives": {"n_spheres": 64, "iterations": 120, "test_iterations": 20, "n_near": 1500, "n_uniform": 800,
                       "label_points": 1024, "plot_instances": 2, "hidden": 64},
    "train_segmentation": {"iterations": 60, "batch_size": 4, "n_points": 512, "width": 16, "eval_every": 30, "log_every": 10},
    "fit_source": {"fit": {"iterations": 120}, "infer": {"n_points": 2000}, "sim_grasps": 10, "torch_threads": 1,
                   "targets": {"n_surface": 6000}},
    "transfer": {"primitive_points": 1024, "infer": {"n_points": 2000}, "fit": {"iterations": 20}},
}


def _merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(a[k], v) if isinstance(v, dict) and isinstance(a.get(k), dict) else v
    return out


def tiny_params(path: Path) -> Path:
    """The project's params.yaml with the tiny overrides above, written to ``path``."""
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    merged = _merge(params, TINY)
    path.write_text(yaml.safe_dump(merged, sort_keys=False))
    return path


def build_tiny_bundle(root: Path, category: str = "mug", verbose: bool = False) -> Path:
    """Run every upstream stage for ``category`` with tiny params into ``root`` (artifacts layout)."""
    from stages import annotate_source, augment, fit_primitives, fit_source, render, train_completion, train_pose, train_segmentation

    root.mkdir(parents=True, exist_ok=True)
    p = str(tiny_params(root / "params.yaml"))
    a = root / "artifacts"
    objects, views = str(a / "augment" / "objects.parquet"), str(a / "render" / "views.mcap")
    steps = [
        ("augment", lambda: augment.main(params=p, out=str(a / "augment"))),
        ("render", lambda: render.main(**_render_kwargs(render, p, a))),
        ("train_pose", lambda: train_pose.main(category=category, params=p, objects=objects, views=views, root=str(root), out=str(a / "train_pose"))),
        ("train_completion", lambda: train_completion.main(category=category, params=p, objects=objects, views=views,
                                                           pose_model=str(a / "train_pose" / "{category}" / "model.pt"), root=str(root),
                                                           out=str(a / "train_completion"))),
        ("fit_primitives", lambda: fit_primitives.main(category=category, params=p, objects=objects, out=str(a / "fit_primitives" / category))),
        ("train_segmentation", lambda: train_segmentation.main(category=category, params=p, objects=objects,
                                                               fit=str(a / "fit_primitives" / category), out=str(a / "train_segmentation" / category))),
        ("annotate_source", lambda: annotate_source.main(category=category, params=p, objects=objects, out=str(a / "annotate_source"))),
        ("fit_source", lambda: fit_source.main(category=category, params=p, source=str(a / "annotate_source"),
                                               completion=str(a / "train_completion"), out=str(a / "fit_source"), simulate=False)),
    ]
    import os

    cwd = os.getcwd()
    os.chdir(root)  # mesh paths in objects.parquet are relative to the folder holding artifacts/
    try:
        for name, fn in steps:
            t = time.perf_counter()
            fn()
            if verbose:
                print(f"{name}: {time.perf_counter() - t:.1f} s", flush=True)
    finally:
        os.chdir(cwd)
    return a


def _render_kwargs(render_mod, params: str, a: Path) -> dict:
    import inspect

    sig = inspect.signature(render_mod.main)
    kw = {"params": params}
    for name, value in (("objects", str(a / "augment" / "objects.parquet")), ("out", str(a / "render")), ("root", str(a.parent))):
        if name in sig.parameters:
            kw[name] = value
    for name, prm in sig.parameters.items():
        if name not in kw and hasattr(prm.default, "default"):
            kw[name] = prm.default.default
    return kw


@pytest.fixture(scope="session")
def tiny_bundle(tmp_path_factory) -> tuple[Path, Path]:
    """(bundle folder, params file) of a tiny bundle trained here (minutes; ``$FUNCGRASP_PREDICT_TINY``
    names a folder where ``build_tiny_bundle`` already ran, to reuse it)."""
    import os

    env = os.environ.get("FUNCGRASP_PREDICT_TINY")
    if env:
        return Path(env) / "artifacts", Path(env) / "params.yaml"
    root = tmp_path_factory.mktemp("bundle")
    return build_tiny_bundle(root, "mug"), root / "params.yaml"


@pytest.fixture(scope="session")
def full_bundle() -> tuple[Path, Path]:
    """(bundle, params) of the pipeline's default profile: ``$FUNCGRASP_PREDICT_BUNDLE`` or the
    checkout's artifacts/ (a ``dvc repro`` run); skipped when neither is complete for the mug."""
    import os

    root = Path(os.environ.get("FUNCGRASP_PREDICT_BUNDLE") or ROOT / "artifacts")
    try:
        Bundle(root).require("mug")
    except FuncGraspError as exc:
        pytest.skip(f"no trained mug bundle ({exc})")
    return root, ROOT / "params.yaml"


def _run_three(scene, bundle: Path, params: Path, tmp_path: Path) -> dict:
    """predict from (1) files with mask and pose, (2) an MCAP recording of the same frame, (3) a
    16-bit PNG without mask or pose; checks what holds for any bundle -> {run: (out, summary)}."""
    from fgcore import gripper
    from fgcore.artifacts import arrow_to_poses
    from fgcore.config import load_params
    from fgcore.grasps import poses_and_widths, read_grasps
    from fgcore.views import View, write_views
    from fgcore.viz.scene import read_scene_counts

    mesh, T_wo, T_wc, depth, mask = scene
    common = ["predict", "--category", "mug", "--bundle", str(bundle), "--params", str(params)]
    runs = {}
    f = write_files(tmp_path / "in1", depth, mask, T_wc)
    rec = tmp_path / "rec.mcap"
    write_views(rec, [View("other", np.where(mask, 0, depth), K, T_wc, mask=np.zeros_like(mask)), View("frame", depth, K, T_wc, mask=mask)])
    f3 = write_files(tmp_path / "in3", depth, png=True)
    args = {
        "files": ["--depth", str(f["depth"]), "--intrinsics", str(f["intrinsics"]), "--mask", str(f["mask"]), "--T-world-cam", str(f["T_world_cam"])],
        "mcap": ["--mcap", str(rec), "--view-index", "1"],
        "segmented": ["--depth", str(f3["depth"]), "--intrinsics", str(f3["intrinsics"])],
    }
    for name, extra in args.items():
        out = tmp_path / f"out_{name}"
        code, text = run_cli(common + extra + ["--out", str(out)])
        assert code == 0, text
        assert "grasps for a mug" in text and "time per step" in text
        for fn in ("grasps.parquet", "scene.mcap", "best.png", "summary.json", "timings.json"):
            assert (out / fn).is_file(), fn
        s = json.loads((out / "summary.json").read_text())
        t = read_grasps(out / "grasps.parquet")
        assert t.num_rows == s["n_grasps"]
        T_obj, _ = poses_and_widths(t)
        T_cam = arrow_to_poses(t.column("T_cam_gripper"))
        np.testing.assert_allclose(T_cam, np.asarray(s["T_cam_obj_est"]) @ T_obj, atol=1e-6)
        assert t.column("rank").to_pylist() == list(range(t.num_rows))
        conf, nv = t.column("confidence").to_numpy(), int(s["stats"].get("n_verified_top", 0))
        tcfg = load_params(params).get("transfer", {})
        k = min(int(tcfg.get("verify_top", 10)), t.num_rows)
        # past the verified top k: confidence order within each tier, the predicted grasps first,
        # then the re-aimed ones (``transfer.infer.reaim``): at most one rise, with no more grasps
        # after it than were re-aimed
        rises = np.nonzero(np.diff(conf[k:]) > 1e-12)[0]
        assert len(rises) <= 1, rises
        cut = k + (int(rises[0]) + 1 if len(rises) else len(conf) - k)
        assert t.num_rows - cut <= int(s["stats"].get("infer_n_reaimed", 0))
        if 0 < k < cut:  # the verified block is the k most confident predicted grasps, reordered
            assert conf[:k].min() >= conf[k:cut].max() - 1e-12
        if not tcfg.get("verify_perturbations", 0):  # held on the completed mesh first, each group by confidence
            for part in (conf[:nv], conf[nv:k]):
                assert (np.diff(part) <= 1e-12).all()
        if t.num_rows:  # every grasp stays above the observed table (world z = 0)
            T_world = np.asarray(s["T_world_cam"]) @ T_cam
            pts = np.einsum("nij,kj->nki", T_world[:, :3, :3], gripper.box_surface_points(0.0, 0.01)) + T_world[:, None, :3, 3]
            assert pts[..., 2].min() > -0.02
            assert "best grasp (camera frame)" in text
        counts = read_scene_counts(out / "scene.mcap")
        assert counts["/tf"] == 2 and counts["/input"] == 1 and counts["/scene"] == 1 and "/primitives" in counts
        runs[name] = (out, s)
    assert runs["files"][1]["mask_source"] == "given" and runs["files"][1]["world_source"] == "given"
    assert runs["mcap"][1]["mask_source"] == "recording" and runs["mcap"][1]["world_source"] == "recording"
    assert runs["segmented"][1]["mask_source"] == "segmented" and runs["segmented"][1]["world_source"] == "table_plane"
    # the recording of the same frame gives byte-identical grasps (exact depth, mask, K and pose)
    assert (runs["mcap"][0] / "grasps.parquet").read_bytes() == (runs["files"][0] / "grasps.parquet").read_bytes()
    assert runs["mcap"][1]["best"] == runs["files"][1]["best"]
    # so are the statistics in summary.json: the wall-clock ones (infer_ms_*) are in timings.json
    assert runs["mcap"][1]["stats"] == runs["files"][1]["stats"]
    assert "infer_ms_collision" in json.loads((runs["files"][0] / "timings.json").read_text())
    return runs


def _true_frame(out: Path, T_cam_obj_true: np.ndarray):
    from fgcore.artifacts import arrow_to_poses
    from fgcore.grasps import read_grasps

    t = read_grasps(out / "grasps.parquet")
    return invert(T_cam_obj_true) @ arrow_to_poses(t.column("T_cam_gripper")), t.column("width").to_numpy()


@pytest.mark.slow
def test_predict_plumbing_with_a_tiny_bundle(scene, tiny_bundle, tmp_path):
    """The whole command on a tiny bundle trained here: files, recording and segmentation paths,
    consistent frames, deterministic outputs (tiny models: no claim about grasp quality)."""
    _run_three(scene, *tiny_bundle, tmp_path)


@pytest.mark.slow
def test_predict_best_grasp_holds_on_the_true_mesh(scene, full_bundle, tmp_path):
    """With the pipeline's trained mug bundle, in the simulator on the *true* mesh under the
    evaluation protocol of the params (``evaluate.open_start``: fully open by default, as evaluate
    scores every method): one of the 3 best grasps of the files run (and so of the recording run,
    byte-identical) holds and at least half of its top 40 do; the segmentation run (no mask, no
    pose) is held to less: one of its 10 best holds. Measured: 12 Dec 2026, segmented best fails
    by dropped_shaking, its second holds; 17 Dec 2026, the bundle of the 12-target profile: files
    best holds, 23 of its top 40; segmented first 5 drop while shaking, 15 of its top 40 hold;
    with the decimated 0.15 / 12 filter decomposition (same day): files best drops while shaking,
    its 2nd holds, 27 of its top 40 (44 grasps); segmented best holds, 26 of its top 40. One grasp
    flips with any change of the filter, so the best alone is not what this test holds."""
    from fgcore.config import from_dict, load_params
    from fgcore.sim import SerialRunner, run_trials
    from fgcore.sim.config import SimConfig

    mesh, T_wo, T_wc, depth, mask = scene
    bundle, params = full_bundle
    runs = _run_three(scene, bundle, params, tmp_path)
    p = load_params(params)
    sim, open_start = from_dict(SimConfig, p.get("sim"), "sim"), bool(p.get("evaluate", {}).get("open_start", True))
    T_cam_obj_true = invert(T_wc) @ T_wo
    for name, top in (("files", 40), ("segmented", 10)):
        T, w = _true_frame(runs[name][0], T_cam_obj_true)
        assert len(T) > 0, name
        res = run_trials(mesh, T[:top], None if open_start else w[:top], sim, SerialRunner(), progress=False)
        held = [r.success for r in res]
        print(name, f"{len(T)} grasps; best {top} on the true mesh:", [r.reason for r in res])
        if name == "files":
            assert any(held[:3]) and sum(held) >= len(held) / 2, (name, res)
        else:
            assert any(held), (name, res)


# ---- the Python API (GraspPredictor), exports, the README example ---------------------------


@pytest.mark.slow
def test_api_gives_the_clis_grasps_and_exports_round_trip(scene, tiny_bundle, tmp_path):
    """GraspPredictor.predict on arrays = funcgrasp predict on the same frame as files (same bytes);
    the ACRONYM h5, Contact-GraspNet npz and ROS 2 MCAP exports read back equal; a Contact-GraspNet
    input npz of the same frame gives the same grasps."""
    import h5py

    from fgcore import GraspPredictor
    from fgcore.grasps import read_grasps

    mesh, T_wo, T_wc, depth, mask = scene
    bundle, params = tiny_bundle
    f = write_files(tmp_path / "in", depth, mask, T_wc)
    out = tmp_path / "cli"
    code, text = run_cli(["predict", "--category", "mug", "--bundle", str(bundle), "--params", str(params), "--out", str(out),
                          "--depth", str(f["depth"]), "--intrinsics", str(f["intrinsics"]), "--mask", str(f["mask"]),
                          "--T-world-cam", str(f["T_world_cam"]), "--format", "acronym,contact_graspnet,ros2"])
    assert code == 0, text
    predictor = GraspPredictor.load(bundle, "mug", params)
    grasps = predictor.predict(np.load(f["depth"]), K, mask=mask, T_world_cam=T_wc, view_id="depth")
    grasps.to_parquet(tmp_path / "api.parquet")
    assert (tmp_path / "api.parquet").read_bytes() == (out / "grasps.parquet").read_bytes()
    assert len(grasps) == read_grasps(out / "grasps.parquet").num_rows
    assert grasps.T_cam_gripper.shape == (len(grasps), 4, 4) and list(grasps.rank) == list(range(len(grasps)))
    np.testing.assert_allclose(grasps.T_world_gripper, T_wc @ grasps.T_cam_gripper, atol=1e-9)
    with h5py.File(out / "grasps.h5", "r") as h5:
        np.testing.assert_array_equal(h5["grasps/transforms"][()], grasps.T_obj_gripper)
        np.testing.assert_array_equal(h5["grasps/qualities/funcgrasp/confidence"][()], grasps.score)
        assert h5["object/file"][()].decode() == "mesh.ply" and (out / "mesh.ply").is_file()
    cgn = np.load(out / "grasps_cgn.npz", allow_pickle=False)
    np.testing.assert_array_equal(cgn["pred_grasps_cam"], grasps.T_cam_gripper)
    np.testing.assert_array_equal(cgn["gripper_openings"], grasps.width)
    np.testing.assert_allclose(cgn["contact_pts"], grasps.contact_cam)
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(out / "grasps_ros2.mcap", "rb") as fh:
        ros = {c.topic: msg for _, c, _, msg in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages()}
    assert len(ros["/grasps"].poses) == len(grasps) and ros["/grasps"].header.frame_id == "camera"
    if len(grasps):
        p = ros["/grasps"].poses[0].position
        np.testing.assert_allclose([p.x, p.y, p.z], grasps.T_cam_gripper[0, :3, 3], atol=1e-12)
    (tmp_path / "cgn").mkdir()
    np.savez(tmp_path / "cgn" / "depth.npz", depth=np.load(f["depth"]), K=K, segmap=np.where(mask, 3, 0).astype(np.int32),
             rgb=np.zeros((*mask.shape, 3), np.uint8))
    code, text = run_cli(["predict", "--category", "mug", "--bundle", str(bundle), "--params", str(params), "--out", str(tmp_path / "npz_out"),
                          "--npz", str(tmp_path / "cgn" / "depth.npz"), "--T-world-cam", str(f["T_world_cam"])])
    assert code == 0, text  # Contact-GraspNet input (segmap id 3 the only one): the same grasps as the files
    assert (tmp_path / "npz_out" / "grasps.parquet").read_bytes() == (out / "grasps.parquet").read_bytes()
    again = predictor.predict(np.load(f["depth"]), K, mask=mask, T_world_cam=T_wc, view_id="depth")  # warm: same frame, same grasps
    np.testing.assert_array_equal(again.T_cam_gripper, grasps.T_cam_gripper)


def _readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    start = text.index("<!-- api-example -->")
    block = text[start:].split("```python\n", 1)[1].split("```", 1)[0]
    return block


@pytest.mark.slow
def test_readme_api_example_runs(tiny_bundle, tmp_path, monkeypatch):
    bundle, params = tiny_bundle
    monkeypatch.chdir(tmp_path)
    code = _readme_example().replace('"artifacts"', repr(str(bundle))).replace('"params.yaml"', repr(str(params)))
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 (the README's own example)
    assert (tmp_path / "grasps_cgn.npz").is_file() and "grasps" in namespace


def _thin_cup(wall: float):
    """A closed thin-walled cup (marching cubes of a 48^3 occupancy grid, ~21k faces, ~9 cm): like a
    completed mug, its quadric decimation to a few hundred faces folds the wall through itself."""
    import trimesh
    from skimage.measure import marching_cubes

    g = np.linspace(-1, 1, 48)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    r = np.sqrt(X**2 + Y**2)
    occ = ((r < 0.7) & (Z > -0.8) & (Z < 0.8)) & ~((r < 0.7 - wall) & (Z > -0.8 + wall))
    v, f, _, _ = marching_cubes(np.pad(occ.astype(np.float32), 1), 0.5)
    return trimesh.Trimesh(v * 0.002, f, process=True)


def _plain_decimation(mesh, n: int):
    """``decimate`` before the clean search (25 Dec 2026): open3d's decimation to n faces, cleaned."""
    import trimesh
    from fgcore.sim.decompose import as_open3d

    d = as_open3d(mesh).simplify_quadric_decimation(n)
    d.remove_degenerate_triangles()
    d.remove_unreferenced_vertices()
    return trimesh.Trimesh(np.asarray(d.vertices), np.asarray(d.triangles), process=True)


def test_predict_decimates_to_the_first_clean_face_count():
    import trimesh
    from fgcore.predict.core import CLEAN_RETRY_FACTORS, decimate
    from fgcore.sim.decompose import is_clean

    cup = _thin_cup(0.08)
    assert is_clean(cup) and CLEAN_RETRY_FACTORS[0] == 2.0
    assert not is_clean(_plain_decimation(cup, 200)) and is_clean(_plain_decimation(cup, 400))
    small = decimate(cup, 200)  # 200 faces fold the wall through itself, 2 x 200 do not
    assert is_clean(small) and 200 < len(small.faces) <= 400
    assert np.array_equal(small.vertices, _plain_decimation(cup, 400).vertices)
    assert np.array_equal(decimate(cup, 200).vertices, small.vertices)  # deterministic
    # a budget that decimates clean is taken as it is: the same mesh as before the search
    assert np.array_equal(decimate(cup, 400).faces, _plain_decimation(cup, 400).faces)
    # nothing clean at any multiple: the decimation to the budget, as before
    crossed = trimesh.util.concatenate([trimesh.creation.box([0.04, 0.01, 0.01]), trimesh.creation.box([0.01, 0.04, 0.01])])
    crossed = trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(crossed.vertices, crossed.faces, 0.001))
    out = decimate(crossed, 200)
    assert not is_clean(out) and np.array_equal(out.vertices, _plain_decimation(crossed, 200).vertices)
