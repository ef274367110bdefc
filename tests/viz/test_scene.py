"""The MCAP scene writer: parses back with the mcap reader, right entity counts, same bytes."""

from __future__ import annotations

import numpy as np
import trimesh
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from fgcore import gripper
from fgcore.transforms import make_transform, rotation_about_z
from fgcore.viz.scene import SceneWriter, read_scene_counts
from fgcore.viz.wire import gripper_segments, success_colors


def _scene(path, n_grasps=5):
    mesh = trimesh.creation.box((0.05, 0.06, 0.1))
    T = make_transform(rotation_about_z(np.linspace(0, 1, n_grasps)), np.zeros((n_grasps, 3)))
    ok = np.arange(n_grasps) % 2 == 0
    with SceneWriter(path, metadata={"stage": "test"}) as sw:
        sw.transform("world", "object", make_transform(np.eye(3), [0, 0, 0.05]), log_time_ns=0)
        sw.mesh("/scene", "object", mesh.vertices, mesh.faces, frame_id="object")
        sw.grippers("/scene", "grasps", T, 0.04, colors=success_colors(ok, n_grasps), frame_id="object")
        sw.grippers("/scene", "each", T, 0.04, frame_id="object", per_grasp=True, log_time_ns=1_000)
        sw.point_cloud("/points", mesh.vertices, frame_id="object")
        sw.spheres("/scene", "primitives", np.array([[0, 0, 0], [np.nan, 0, 0]]), 0.01, log_time_ns=1_000)
    return mesh


def test_scene_parses_with_right_counts(tmp_path):
    path = tmp_path / "scene.mcap"
    _scene(path, n_grasps=5)
    counts = read_scene_counts(path)
    # t=0: object mesh + one all-grasps entity; t=1000: 5 per-grasp entities + primitives
    assert counts == {"/tf": 1, "/scene": 2 + 5 + 1, "/points": 1}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        times = [m.log_time for _, _, m in reader.iter_messages()]
        assert times == sorted(times)
        fh.seek(0)
        for schema, channel, message, msg in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/scene"]):
            for e in msg.entities:
                if e.id == "grasps":
                    assert len(e.lines[0].points) == 5 * 8  # 4 segments x 2 ends per gripper
                    assert len(e.lines[0].colors) == 5 * 8
                if e.id == "object":
                    assert len(e.triangles[0].indices) == 3 * 12
                if e.id == "primitives":
                    assert len(e.spheres) == 1  # the NaN centre is skipped


def test_scene_bytes_identical(tmp_path):
    _scene(tmp_path / "a.mcap")
    _scene(tmp_path / "b.mcap")
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()


def test_point_cloud_packing(tmp_path):
    pts = np.array([[0.1, 0.2, 0.3], [-1.0, 2.0, 0.5]], dtype=np.float32)
    with SceneWriter(tmp_path / "p.mcap") as sw:
        sw.point_cloud("/points", pts, colors=[[1, 0, 0, 1], [0, 1, 0, 0.5]])
    with open(tmp_path / "p.mcap", "rb") as fh:
        (_, _, _, msg), = list(make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    rec = np.frombuffer(msg.data, dtype=[("xyz", "<f4", (3,)), ("rgba", "u1", (4,))])
    assert msg.point_stride == 16
    assert np.array_equal(rec["xyz"], pts)
    assert rec["rgba"].tolist() == [[255, 0, 0, 255], [0, 255, 0, 128]]


def test_gripper_wire_contacts_on_fingers():
    T = make_transform(rotation_about_z(0.3), [0.1, 0.0, 0.2])[None]
    w = 0.05
    seg = gripper_segments(T, w)[0]
    c = gripper.contacts(T, np.array([w]))[0]  # (2, 3) left, right
    for contact, finger in zip(c, seg[2:]):
        a, b = finger
        # the contact lies on the finger segment: collinear and between the ends
        t = np.dot(contact - a, b - a) / np.dot(b - a, b - a)
        assert 0 < t < 1
        np.testing.assert_allclose(a + t * (b - a), contact, atol=1e-12)


def test_failed_writer_leaves_no_file(tmp_path):
    path = tmp_path / "x.mcap"
    try:
        with SceneWriter(path) as sw:
            sw.mesh("/scene", "bad", np.zeros((3, 3)), np.array([[0, 1, 5]]))
    except ValueError:
        pass
    assert not path.exists()
