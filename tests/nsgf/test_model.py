import pytest
import torch
from scipy.spatial.transform import Rotation

from fgcore.errors import FuncGraspError
from fgcore.nsgf.model import (
    NSGFConfig,
    build_model,
    frame_matrix,
    frame_to_rotation_6d,
    load_nsgf,
    orient_inward,
    rotation_6d_to_frame,
    save_nsgf,
)

SMALL = NSGFConfig(trunk_layers=3, trunk_hidden=32, trunk_out=32, head_layers=2, head_hidden=16)


def test_rotation_6d_round_trip():
    R = torch.as_tensor(Rotation.random(200, random_state=0).as_matrix(), dtype=torch.float64)
    a, t = R[:, :, 2], R[:, :, 1]
    a2, t2, b2 = rotation_6d_to_frame(frame_to_rotation_6d(a, t))
    assert torch.allclose(frame_matrix(a2, t2, b2), R, atol=1e-10)


def test_rotation_6d_gram_schmidt_gives_rotations():
    x = torch.randn(500, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    a, t, b = rotation_6d_to_frame(x)
    R = frame_matrix(a, t, b)
    eye = torch.eye(3, dtype=torch.float64).expand(500, 3, 3)
    assert torch.allclose(R.transpose(1, 2) @ R, eye, atol=1e-10)
    assert torch.allclose(torch.linalg.det(R), torch.ones(500, dtype=torch.float64), atol=1e-10)
    # the approach is the first vector's direction, unchanged by Gram-Schmidt
    assert torch.allclose(a, x[:, :3] / x[:, :3].norm(dim=1, keepdim=True))
    # scaling either 3-vector does not change the frame
    a3, t3, _ = rotation_6d_to_frame(torch.cat([3 * x[:, :3], 0.5 * x[:, 3:]], 1))
    assert torch.allclose(a3, a) and torch.allclose(t3, t)


def test_outputs_shapes_ranges_and_orientation():
    m = build_model(SMALL, 0)
    p = torch.rand(64, 3) - 0.5
    out = m(p, torch.zeros(64, 16))
    assert out.logit.shape == (64,) and out.width.shape == (64,)
    assert ((out.width > 0) & (out.width < 0.08)).all()
    assert torch.allclose(torch.cross(out.tangential, out.approach, dim=-1), out.baseline, atol=1e-6)
    n = torch.nn.functional.normalize(torch.randn(64, 3), dim=-1)
    o = orient_inward(out, n)
    assert ((o.baseline * n).sum(-1) <= 1e-7).all()
    assert torch.allclose(torch.cross(o.tangential, o.approach, dim=-1), o.baseline, atol=1e-6)


def test_same_seed_same_weights_and_save_load_round_trip(tmp_path):
    a, b, c = build_model(SMALL, 3), build_model(SMALL, 3), build_model(SMALL, 4)
    sa = a.state_dict()
    assert all(torch.equal(sa[k], v) for k, v in b.state_dict().items())
    assert not all(torch.equal(sa[k], v) for k, v in c.state_dict().items())
    save_nsgf(a, tmp_path / "m.pt", {"category": "mug"})
    save_nsgf(b, tmp_path / "n.pt", {"category": "mug"})
    assert (tmp_path / "m.pt").read_bytes() == (tmp_path / "n.pt").read_bytes()
    m, meta = load_nsgf(tmp_path / "m.pt")
    assert meta == {"category": "mug"} and m.cfg == SMALL
    p = torch.rand(10, 3)
    assert torch.equal(m(p, torch.zeros(10, 16)).logit, a.eval()(p, torch.zeros(10, 16)).logit)


def test_load_bad_files(tmp_path):
    with pytest.raises(FuncGraspError, match="not found"):
        load_nsgf(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(FuncGraspError, match="junk.pt"):
        load_nsgf(tmp_path / "junk.pt")
    torch.save({"format": "other"}, tmp_path / "other.pt")
    with pytest.raises(FuncGraspError, match="not an NSGF file"):
        load_nsgf(tmp_path / "other.pt")
