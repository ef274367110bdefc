"""ACRONYM h5 I/O: round trip of our export, the real sample files, bad inputs."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from fgcore.acronym import load_acronym_grasps, load_acronym_mesh, read_acronym, write_acronym_h5
from fgcore.errors import FuncGraspError
from fgcore.transforms import is_rigid


def _poses(n: int, seed: int = 0) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    T[:, :3, 3] = rng.normal(size=(n, 3)) * 0.1
    return T


def test_h5_round_trip(tmp_path):
    T = _poses(7)
    ok = np.array([1, 0, 1, 1, 0, 0, 1], dtype=bool)
    path = tmp_path / "labels.h5"
    write_acronym_h5(path, T, ok, mesh_file="mesh.ply", scale=1.0, mass=0.05, friction=1.0, density=150.0,
                     failure_reason=[None if s else "dropped_shaking" for s in ok], widths=np.full(7, 0.03))
    g = read_acronym(path)
    np.testing.assert_array_equal(g.transforms, T)
    np.testing.assert_array_equal(g.success, ok)
    assert (g.mesh_file, g.scale, g.mass, g.friction, g.density) == ("mesh.ply", 1.0, 0.05, 1.0, 150.0)
    with h5py.File(path) as h5:  # the keys ACRONYM's own tools read
        assert h5["grasps/qualities/flex/object_in_gripper"].dtype == np.int64
        assert h5["gripper/type"][()].decode() == "panda"
        assert [r.decode() for r in h5["grasps/qualities/funcgrasp/failure_reason"][()]][1] == "dropped_shaking"
    assert not list(tmp_path.glob(".*tmp"))  # atomic: no temporary left


def test_missing_key_names_file_and_key(tmp_path):
    path = tmp_path / "bad.h5"
    with h5py.File(path, "w") as h5:
        h5.create_dataset("grasps/transforms", data=_poses(2))
    with pytest.raises(FuncGraspError, match=r"bad\.h5.*object_in_gripper"):
        read_acronym(path)
    with pytest.raises(FuncGraspError, match="not found"):
        read_acronym(tmp_path / "nope.h5")
    (tmp_path / "junk.h5").write_text("not hdf5")
    with pytest.raises(FuncGraspError, match="HDF5"):
        read_acronym(tmp_path / "junk.h5")
    with pytest.raises(FuncGraspError, match="labels"):
        write_acronym_h5(tmp_path / "x.h5", _poses(3), np.ones(2, bool), mesh_file="m.ply")


def test_real_acronym_files(acronym_dir):
    for f in sorted((acronym_dir / "grasps").glob("*.h5")):
        T, ok, mesh_file, scale = load_acronym_grasps(f)
        assert T.shape == (2000, 4, 4) and ok.shape == (2000,)
        assert is_rigid(T).all()
        assert 0.5 < ok.mean() < 0.95
        mesh = load_acronym_mesh(f)
        # successful grasp centres (contact depth along approach) lie within the scaled mesh bounds
        centres = T[ok, :3, 3] + 0.1034 * T[ok, :3, 2]
        lo, hi = mesh.bounds
        assert np.mean(((centres > lo - 0.01) & (centres < hi + 0.01)).all(axis=1)) > 0.95


@pytest.mark.parametrize(
    "mesh_file, scale, match",
    [
        ("/etc/passwd", 1.0, r"object/file '/etc/passwd' must be a path inside the data root"),
        ("../../outside/mesh.obj", 1.0, r"must be a path inside the data root"),
        ("meshes/../../x.obj", 1.0, r"must be a path inside the data root"),
        ("meshes/box.obj", 80000.0, r"object/scale 80000 makes the object 8e\+03 m across"),
        ("meshes/box.obj", 1e-5, r"object/scale 1e-05 makes the object 1e-06 m across"),
    ],
)
def test_hostile_object_file_and_scale_are_refused(tmp_path, mesh_file, scale, match):
    import trimesh

    from fgcore.dataset.loaders import load_acronym

    (tmp_path / "meshes").mkdir()
    trimesh.creation.box((0.1, 0.1, 0.1)).export(tmp_path / "meshes" / "box.obj")
    (tmp_path / "grasps").mkdir()
    h5 = tmp_path / "grasps" / "Mug_abc_0.1.h5"
    write_acronym_h5(h5, _poses(2), np.array([1, 0], dtype=bool), mesh_file=mesh_file, scale=scale)
    for load in (load_acronym_mesh, load_acronym):
        with pytest.raises(FuncGraspError, match=match):
            load(h5, tmp_path)
