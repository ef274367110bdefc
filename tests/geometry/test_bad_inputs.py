"""Bad views give one-line named errors; the inference loop goes on and counts them."""

from __future__ import annotations

import copy

import numpy as np
import pyarrow.parquet as pq
import pytest

from fgcore.errors import FuncGraspError
from fgcore.geometry.config import InferGeometryConfig
from fgcore.geometry.field import ShapeField
from fgcore.geometry.infer import GEOMETRY_SCHEMA, run_infer_geometry
from fgcore.geometry.pose import check_cloud

from .conftest import HullCompletion, OraclePose


def _bad(view, kind):
    v = copy.deepcopy(view)
    v.view_id = f"sphere/{kind}"
    if kind == "empty":
        v.mask = np.zeros_like(v.mask)
    elif kind == "tiny":
        keep = np.zeros_like(v.mask)
        idx = np.argwhere(v.mask)[:5]
        keep[idx[:, 0], idx[:, 1]] = True
        v.mask = keep
    elif kind == "nan":
        v.depth = v.depth.copy()
        v.depth[v.mask] = np.nan
    return v


@pytest.mark.parametrize("kind,match", [("empty", "empty object mask"), ("tiny", "need >= 50"), ("nan", "NaN")])
def test_from_view_names_the_view(sphere_view, kind, match):
    with pytest.raises(FuncGraspError, match=match) as exc:
        ShapeField.from_view(_bad(sphere_view, kind), None, None)
    assert f"sphere/{kind}" in str(exc.value) and "\n" not in str(exc.value)


def test_check_cloud_rejects_nan_and_shape():
    with pytest.raises(FuncGraspError, match="NaN"):
        check_cloud(np.array([[0, 0, np.nan]] * 100), 10, "v")
    with pytest.raises(FuncGraspError, match=r"\(N, 3\)"):
        check_cloud(np.zeros((10, 2)), 1, "v")


def test_inference_loop_continues_and_counts(tmp_path, sphere_view, sphere_mesh):
    s = float(np.linalg.norm(sphere_mesh.extents))
    pose = OraclePose(sphere_view.T_cam_obj, s, sphere_view.partial_cloud())
    views = [_bad(sphere_view, "empty"), sphere_view, _bad(sphere_view, "nan"), _bad(sphere_view, "tiny")]
    cfg = InferGeometryConfig(n_eval_points=500, n_iou_points=2000, figure_views=1, oracle_pose=True)
    m = run_infer_geometry(views, {"sphere": sphere_mesh}, pose, HullCompletion(), cfg, "bowl", tmp_path, 32, 3.0, 256)
    assert m["n_views"] == 4 and m["n_ok"] == 1 and m["n_failed"] == 3
    assert m["failures"] == {"empty mask": 1, "NaN": 1, "too few points": 1}
    assert m["pose"]["rot_deg_mean"] < 1e-3 and m["pose"]["trans_cm_mean"] < 1e-3
    # the hull of one view of a sphere: a real but imperfect completion
    assert 0.3 < m["estimated_pose"]["iou"] < 1 and m["estimated_pose"]["completeness"] < 0.1
    t = pq.read_table(tmp_path / "geometry.parquet")
    assert t.schema.metadata[b"funcgrasp.schema"] == b"geometry/v1" and t.num_rows == 4
    assert t.column("status").to_pylist() == ["failed", "ok", "failed", "failed"]
    assert all(e and "sphere/" in e for e in t.column("error").to_pylist()[::2])
    f = ShapeField.load(tmp_path / "fields" / "sphere__0.npz")
    assert f.resolution == HullCompletion.out_resolution and f.feature_grid.shape[0] == 16
    assert (tmp_path / "scene.mcap").stat().st_size > 0 and (tmp_path / "completion.png").stat().st_size > 0
    assert {f.name for f in GEOMETRY_SCHEMA} >= {"view_id", "T_cam_obj_est", "T_cam_obj_true", "mesh_path", "status"}
