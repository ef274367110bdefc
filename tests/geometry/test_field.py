"""ShapeField: trilinear sampling, confidence vs finite differences, persistence."""

from __future__ import annotations

import numpy as np
import torch

from fgcore.dataset import procedural
from fgcore.geometry import synth
from fgcore.geometry.field import ShapeField
from fgcore.geometry.tsdf import voxel_centres


def _field(seed=0, R=8, scale=0.2):
    rng = np.random.default_rng(seed)
    return ShapeField(rng.uniform(0, 1, (R, R, R)), rng.normal(size=(16, R, R, R)), scale, np.eye(4))


def test_values_at_voxel_centres_and_outside():
    f = _field()
    c = voxel_centres(8).reshape(-1, 3) * f.scale
    assert torch.allclose(f.occupancy(c), f.occupancy_grid.reshape(-1), atol=1e-5)
    assert torch.allclose(f.features(c), f.feature_grid.reshape(16, -1).T, atol=1e-5)
    assert torch.all(f.occupancy(np.array([[0.2, 0, 0], [0, -0.3, 0.1]])) == 0)
    assert f.features(np.zeros((5, 3))).shape == (5, 16)


def test_confidence_matches_finite_differences():
    f = _field(1)
    rng = np.random.default_rng(2)
    p = rng.uniform(-0.4, 0.4, (200, 3)) * f.scale
    conf = f.confidence(p).numpy()
    eps = 1e-5
    grad = np.zeros_like(p)
    with torch.no_grad():
        for k in range(3):
            d = np.zeros(3)
            d[k] = eps
            grad[:, k] = (f.occupancy(torch.tensor(p + d, dtype=torch.float64).float()).double().numpy()
                          - f.occupancy(torch.tensor(p - d, dtype=torch.float64).float()).double().numpy()) / (2 * eps)
    fd = np.linalg.norm(grad, axis=1)
    ok = np.abs(conf - fd) <= 0.02 * fd + 1e-2 * conf.mean()
    assert ok.mean() > 0.97, np.abs(conf - fd).max()


def test_confidence_of_linear_field_is_constant():
    R, s = 8, 0.2
    c = voxel_centres(R)
    occ = 0.5 + 0.4 * c[..., 0]  # dO/dx_norm = 0.4 -> dO/dx = 0.4 / s
    f = ShapeField(occ, np.zeros((16, R, R, R)), s)
    p = np.random.default_rng(0).uniform(-0.4, 0.4, (50, 3)) * s
    assert np.allclose(f.confidence(p).numpy(), 0.4 / s, rtol=1e-4)


def test_save_load_round_trip_is_byte_identical(tmp_path):
    f = _field(3)
    f.T_cam_obj_true, f.scale_true = np.eye(4) * 2, 0.3
    f.save(tmp_path / "a.npz")
    f.save(tmp_path / "b.npz")
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
    g = ShapeField.load(tmp_path / "a.npz")
    assert torch.equal(g.occupancy_grid, f.occupancy_grid) and g.scale == f.scale and g.scale_true == 0.3
    assert torch.allclose(g.feature_grid, f.feature_grid, atol=1e-2)


def test_from_mesh_uses_the_true_frame():
    from .conftest import HullCompletion

    m = procedural.generate("bowl", np.random.default_rng(0)).mesh
    f = ShapeField.from_mesh(m, HullCompletion(), np.random.default_rng(1), n_views=2, width=160, height=120,
                             K=synth.intrinsics(160, 120))
    assert np.array_equal(f.T_cam_obj, np.eye(4)) and abs(f.scale - np.linalg.norm(m.extents)) < 1e-12
    inside = f.occupancy(np.zeros((1, 3)) + [0, 0, -0.5 * m.extents[2] + 0.002])  # the bowl's floor
    assert float(inside[0]) > 0.5
    assert float(f.occupancy(np.array([[0.0, 0.0, 0.45 * f.scale]]))[0]) < 0.5  # free air above the rim
