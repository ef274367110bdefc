"""fgcore.views: the View, the MCAP recording format, and reading a user's recording."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest
from mcap.writer import Writer

from fgcore.errors import ConfigError, FuncGraspError
from fgcore.transforms import apply, invert, look_at, make_transform, rotation_about_z
from fgcore.views import View, matrix_to_quat, quat_to_matrix, read_views, write_views
from fgcore.viz.mcap_out import McapOut

K = np.array([[505.0, 0, 319.5], [0, 505.0, 239.5], [0, 0, 1]])


def _views(n=3, h=48, w=64, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        d = rng.uniform(0.3, 1.5, (h, w)).astype(np.float32)
        d[:3] = 0.0
        m = rng.random((h, w)) > 0.5
        T_wc = look_at([0.6, 0.2 * k - 0.3, 0.5], [0, 0, 0.05])
        T_wo = make_transform(rotation_about_z(0.7 * k + 0.1), [0.01 * k, 0.0, 0.05])
        Kk = K * [[w / 640], [h / 480], [1]]
        out.append(View(f"obj{k}/0", d, Kk, T_wc, m, T_wo, object_id=f"obj{k}", category="mug", split="test"))
    return out


def test_round_trip_bit_exact(tmp_path):
    views = _views()
    assert write_views(tmp_path / "v.mcap", views) == 3
    back = list(read_views(tmp_path / "v.mcap"))
    assert len(back) == 3
    for k, (a, b) in enumerate(zip(views, back)):
        assert b.view_id == a.view_id and b.object_id == a.object_id and b.category == "mug" and b.split == "test"
        assert b.log_time_ns == k * 100_000_000
        assert b.depth.dtype == np.float32 and np.array_equal(a.depth, b.depth)
        assert np.array_equal(a.mask, b.mask)
        assert np.array_equal(a.K, b.K)
        assert np.array_equal(a.T_world_cam, b.T_world_cam)
        assert np.array_equal(a.T_world_obj, b.T_world_obj)


def test_same_views_same_bytes(tmp_path):
    write_views(tmp_path / "a.mcap", _views())
    write_views(tmp_path / "b.mcap", _views())
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()
    write_views(tmp_path / "c.mcap", _views(seed=1))
    assert (tmp_path / "a.mcap").read_bytes() != (tmp_path / "c.mcap").read_bytes()


def test_16uc1_is_lossless_for_millimetre_quantised_depth(tmp_path):
    """The render's quantize_mm depth (float32 round(d * 1000) / 1000) survives 16UC1 bit for bit."""
    rng = np.random.default_rng(5)
    d = rng.uniform(0.25, 3.86, (30, 40)).astype(np.float32)
    d[rng.random((30, 40)) < 0.1] = 0.0
    q = np.round(d * np.float32(1000.0)) / np.float32(1000.0)
    views = [View("q", q.astype(np.float32), np.array([[50.0, 0, 20], [0, 50.0, 15], [0, 0, 1]]), np.eye(4))]
    write_views(tmp_path / "q.mcap", views, depth_encoding="16UC1")
    (b,) = read_views(tmp_path / "q.mcap")
    assert b.depth.dtype == np.float32 and np.array_equal(b.depth, views[0].depth)


def test_16uc1_needs_quantised_noise():
    from fgcore.config import from_dict
    from fgcore.render.config import RenderConfig

    with pytest.raises(ConfigError, match="render.depth_encoding: 16UC1 stores whole millimetres"):
        from_dict(RenderConfig, {"noise": {"quantize_mm": False}}, "render")
    assert from_dict(RenderConfig, {"noise": {"quantize_mm": False}, "depth_encoding": "32FC1"}, "render").depth_encoding == "32FC1"


def test_16uc1_millimetres(tmp_path):
    views = _views(1)
    write_views(tmp_path / "mm.mcap", views, depth_encoding="16UC1")
    (b,) = read_views(tmp_path / "mm.mcap")
    assert np.abs(b.depth - views[0].depth).max() <= 0.0005 + 1e-6
    assert np.array_equal(b.depth == 0, views[0].depth == 0)


def test_quaternion_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = rng.normal(size=4)
        R = quat_to_matrix(q)
        np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(R)), R, atol=1e-12)
    for angle in (0.0, np.pi, -np.pi / 2):  # trace <= 0 branches
        R = rotation_about_z(angle)
        np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(R)), R, atol=1e-12)


def test_partial_cloud_of_a_plane():
    """Depth of a fronto-parallel plane at z = 0.7 m back-projects onto it, rays through pixels."""
    h, w = 48, 64
    d = np.full((h, w), 0.7, dtype=np.float32)
    mask = np.zeros((h, w), bool)
    mask[10:20, 5:30] = True
    d[12, 7] = 0.0  # no return inside the mask is dropped
    T_wc = look_at([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], up=(0, 1, 0))
    v = View("p", d, K, T_wc, mask)
    pts = v.partial_cloud()
    assert pts.shape == (mask.sum() - 1, 3) and pts.dtype == np.float32
    np.testing.assert_allclose(pts[:, 2], 0.7, atol=1e-6)
    # reprojection lands on the pixel centres of the mask
    uv = pts[:, :2] / pts[:, 2:] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    assert np.abs(uv - np.round(uv)).max() < 1e-3
    u, vv = np.round(uv).astype(int).T
    assert mask[vv, u].all()
    # world frame: the camera looks down from z = 1, so the plane is z = 0.3 in the world
    np.testing.assert_allclose(v.partial_cloud("world")[:, 2], 0.3, atol=1e-6)
    with pytest.raises(FuncGraspError):
        v.partial_cloud("object")


def test_partial_cloud_of_a_sphere():
    """Analytic depth of a sphere: back-projected points lie on the sphere."""
    h, w = 120, 160
    Ks = np.array([[150.0, 0, 79.5], [0, 150.0, 59.5], [0, 0, 1]])
    c, r = np.array([0.02, -0.01, 0.6]), 0.1
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    ray = np.stack([(u - Ks[0, 2]) / Ks[0, 0], (v - Ks[1, 2]) / Ks[1, 1], np.ones_like(u, float)], -1)
    a = (ray**2).sum(-1)
    b = -2 * (ray @ c)
    disc = b**2 - 4 * a * (c @ c - r * r)
    hit = disc > 0
    z = np.where(hit, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), 0).astype(np.float32)
    view = View("s", z, Ks, np.eye(4), hit)
    pts = view.partial_cloud()
    assert len(pts) == hit.sum()
    np.testing.assert_allclose(np.linalg.norm(pts - c, axis=1), r, atol=2e-6)
    T_wo = make_transform(np.eye(3), c)
    obj = View("s", z, Ks, np.eye(4), hit, T_wo).partial_cloud("object")
    np.testing.assert_allclose(np.linalg.norm(obj, axis=1), r, atol=2e-6)


def _user_recording(path, *, with_mask, encoding="protobuf", mask_first=False):
    """A recording like a user's: own topic names, tf chain world->base->camera_link, no metadata."""
    from foxglove.messages import CameraCalibration, FrameTransform, FrameTransforms, Quaternion, RawImage, Timestamp, Vector3

    depth = np.full((30, 40), 0.9, dtype=np.float32)
    depth[5:10, 5:10] = 0.5
    mm = np.round(depth * 1000).astype("<u2")
    mask = np.zeros((30, 40), np.uint8)
    mask[5:10, 5:10] = 1
    T_wb = make_transform(rotation_about_z(0.5), [1.0, 0.0, 0.2])
    T_bc = look_at([0.1, 0.0, 0.6], [0.4, 0.0, 0.0])

    def tf(parent, child, T, ns):
        q = matrix_to_quat(T[:3, :3])
        return FrameTransform(
            timestamp=Timestamp(sec=ns // 10**9, nsec=ns % 10**9), parent_frame_id=parent, child_frame_id=child,
            translation=Vector3(x=T[0, 3], y=T[1, 3], z=T[2, 3]), rotation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]),
        )

    stamps = [5 * 10**9 + 33_000_000 * i for i in range(2)]
    if encoding == "protobuf":
        with open(path, "wb") as fh:
            out = McapOut(fh)
            out.write("/tf_static", FrameTransforms(transforms=[tf("world", "base", T_wb, 0)]), stamps[0] - 10)
            for i, ns in enumerate(stamps):
                ts = Timestamp(sec=ns // 10**9, nsec=ns % 10**9)
                out.write("/tf", FrameTransforms(transforms=[tf("base", "camera_link", T_bc, ns)]), ns)
                cal = CameraCalibration(timestamp=ts, frame_id="camera_link", width=40, height=30, K=[40.0, 0, 19.5, 0, 40.0, 14.5, 0, 0, 1])
                img = RawImage(timestamp=ts, frame_id="camera_link", width=40, height=30, encoding="16UC1", step=80, data=mm.tobytes())
                m = RawImage(timestamp=ts, frame_id="camera_link", width=40, height=30, encoding="mono8", step=40, data=mask.tobytes())
                if with_mask and mask_first:
                    out.write("/k4a/mask", m, ns + 1)
                out.write("/k4a/depth", img, ns + 2)  # log times differ from header stamps
                out.write("/k4a/calibration", cal, ns + 3)
                if with_mask and not mask_first:
                    out.write("/k4a/mask", m, ns + 40_000_000)  # the mask arrives after the next frame
            out.finish()
    else:  # foxglove JSON encoding
        with open(path, "wb") as fh:
            w = Writer(fh)
            w.start()
            sid = w.register_schema("foxglove.RawImage", "jsonschema", b"{}")
            cs = w.register_schema("foxglove.CameraCalibration", "jsonschema", b"{}")
            dc = w.register_channel("/k4a/depth", "json", sid)
            cc = w.register_channel("/k4a/calibration", "json", cs)
            for ns in stamps:
                st = {"sec": ns // 10**9, "nsec": ns % 10**9}
                img = {"timestamp": st, "frame_id": "cam", "width": 40, "height": 30, "encoding": "32FC1", "step": 160,
                       "data": base64.b64encode(depth.astype("<f4").tobytes()).decode()}
                cal = {"timestamp": st, "frame_id": "cam", "width": 40, "height": 30, "K": [40.0, 0, 19.5, 0, 40.0, 14.5, 0, 0, 1]}
                w.add_message(dc, log_time=ns, publish_time=ns, data=json.dumps(img).encode())
                w.add_message(cc, log_time=ns, publish_time=ns, data=json.dumps(cal).encode())
            w.finish()
    return depth, mask > 0, T_wb @ T_bc


@pytest.mark.parametrize("mask_first", [False, True])
def test_user_recording_with_tf_chain(tmp_path, mask_first):
    depth, mask, T_wc = _user_recording(tmp_path / "u.mcap", with_mask=True, mask_first=mask_first)
    views = list(read_views(tmp_path / "u.mcap", topic_prefix="/k4a"))
    assert [v.view_id for v in views] == ["view_000000", "view_000001"]
    for v in views:
        assert v.object_id is None and v.T_world_obj is None and v.frame_id == "camera_link"
        assert np.abs(v.depth - depth).max() < 1e-6
        assert np.array_equal(v.mask, mask)
        np.testing.assert_allclose(v.T_world_cam, T_wc, atol=1e-9)
        assert len(v.partial_cloud()) == mask.sum()


def test_user_recording_without_mask_json(tmp_path):
    depth, _, _ = _user_recording(tmp_path / "j.mcap", with_mask=False, encoding="json")
    views = list(read_views(tmp_path / "j.mcap", topic_prefix="/k4a"))
    assert len(views) == 2
    assert views[0].mask is None
    assert np.array_equal(views[0].depth, depth)
    assert np.array_equal(views[0].T_world_cam, np.eye(4))  # no tf: the world is the camera
    assert len(views[0].partial_cloud()) == depth.size


def test_bad_inputs(tmp_path):
    with pytest.raises(FuncGraspError, match="not found"):
        list(read_views(tmp_path / "missing.mcap"))
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n garbage")
    with pytest.raises(FuncGraspError, match="bad.mcap"):
        list(read_views(bad))
    write_views(tmp_path / "v.mcap", _views(1))
    with pytest.raises(FuncGraspError, match="no depth topic '/other/depth'"):
        list(read_views(tmp_path / "v.mcap", topic_prefix="/other"))
    # a truncated file
    data = (tmp_path / "v.mcap").read_bytes()
    (tmp_path / "t.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(FuncGraspError, match="t.mcap"):
        list(read_views(tmp_path / "t.mcap"))
    with pytest.raises(FuncGraspError, match="mask"):
        View("x", np.zeros((4, 5)), K, np.eye(4), np.zeros((5, 4), bool))
    with pytest.raises(FuncGraspError, match="depth_encoding"):
        write_views(tmp_path / "e.mcap", _views(1), depth_encoding="8UC3")
    assert not (tmp_path / "e.mcap").exists()


def test_mismatched_image_sizes(tmp_path):
    from foxglove.messages import CameraCalibration, RawImage

    with open(tmp_path / "m.mcap", "wb") as fh:
        out = McapOut(fh)
        out.write("/camera/calibration", CameraCalibration(frame_id="camera", width=64, height=48, K=list(K.reshape(-1))), 1)
        out.write("/camera/depth", RawImage(frame_id="camera", width=32, height=24, encoding="32FC1", step=128, data=bytes(128 * 24)), 1)
        out.finish()
    with pytest.raises(FuncGraspError, match="/camera/calibration is 64x48 but /camera/depth is 32x24"):
        list(read_views(tmp_path / "m.mcap"))


def test_t_cam_obj_consistent():
    v = _views(1)[0]
    p_obj = np.array([[0.01, 0.02, 0.03]])
    np.testing.assert_allclose(apply(v.T_cam_obj, p_obj), apply(invert(v.T_world_cam) @ v.T_world_obj, p_obj))


_SEP = "=" * 80
_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_MSGDEFS = {
    "sensor_msgs/msg/Image": "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n"
    f"{_SEP}\nMSG: std_msgs/Header\n{_HEADER}{_SEP}\nMSG: builtin_interfaces/Time\n{_TIME}",
    "sensor_msgs/msg/CameraInfo": "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\n"
    f"float64[9] r\nfloat64[12] p\n{_SEP}\nMSG: std_msgs/Header\n{_HEADER}{_SEP}\nMSG: builtin_interfaces/Time\n{_TIME}",
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n"
    f"{_SEP}\nMSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n"
    f"{_SEP}\nMSG: std_msgs/Header\n{_HEADER}{_SEP}\nMSG: builtin_interfaces/Time\n{_TIME}"
    f"{_SEP}\nMSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
    f"{_SEP}\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n{_SEP}\nMSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
}


def test_ros2_recording(tmp_path):
    """An Azure-Kinect-ROS-driver-like recording: sensor_msgs Image 16UC1, CameraInfo, /tf_static."""
    from mcap_ros2.writer import Writer as Ros2Writer

    depth = np.full((30, 40), 0.8, dtype=np.float32)
    depth[10:20, 10:30] = 0.65
    mm = np.round(depth * 1000).astype("<u2")
    T_wc = look_at([0.5, 0.0, 0.5], [0.0, 0.0, 0.0])
    q = matrix_to_quat(T_wc[:3, :3])
    with open(tmp_path / "ros.mcap", "wb") as fh:
        w = Ros2Writer(fh)
        sch = {k: w.register_msgdef(k, v) for k, v in _MSGDEFS.items()}
        hdr = {"stamp": {"sec": 7, "nanosec": 5}, "frame_id": "depth_camera_link"}
        tf = {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "world"}, "child_frame_id": "depth_camera_link",
              "transform": {"translation": dict(zip("xyz", T_wc[:3, 3])), "rotation": dict(zip("xyzw", q))}}
        w.write_message("/tf_static", sch["tf2_msgs/msg/TFMessage"], {"transforms": [tf]}, log_time=1)
        info = {"header": hdr, "height": 30, "width": 40, "distortion_model": "rational_polynomial", "d": [0.0] * 8,
                "k": [40.0, 0, 19.5, 0, 40.0, 14.5, 0, 0, 1], "r": [1.0, 0, 0, 0, 1, 0, 0, 0, 1], "p": [0.0] * 12}
        img = {"header": hdr, "height": 30, "width": 40, "encoding": "16UC1", "is_bigendian": 0, "step": 80, "data": mm.tobytes()}
        w.write_message("/depth/camera_info", sch["sensor_msgs/msg/CameraInfo"], info, log_time=10)
        w.write_message("/depth/image_raw", sch["sensor_msgs/msg/Image"], img, log_time=11)
        w.finish()
    (v,) = read_views(tmp_path / "ros.mcap", depth_topic="/depth/image_raw", calibration_topic="/depth/camera_info")
    assert v.mask is None and v.frame_id == "depth_camera_link" and v.log_time_ns == 11
    assert np.abs(v.depth - depth).max() < 1e-6
    assert v.K[0, 0] == 40.0 and v.K[1, 2] == 14.5
    np.testing.assert_allclose(v.T_world_cam, T_wc, atol=1e-9)


def test_filters_skip_other_views(tmp_path):
    views = _views(3)
    views[1].category = "bowl"
    views[2].split = "train"
    write_views(tmp_path / "v.mcap", views)
    assert [v.view_id for v in read_views(tmp_path / "v.mcap", categories=["mug"])] == ["obj0/0", "obj2/0"]
    assert [v.view_id for v in read_views(tmp_path / "v.mcap", categories=["mug"], splits={"test"})] == ["obj0/0"]
    (v,) = read_views(tmp_path / "v.mcap", object_ids=["obj1"])
    assert np.array_equal(v.depth, views[1].depth) and np.array_equal(v.T_world_obj, views[1].T_world_obj)
    assert list(read_views(tmp_path / "v.mcap", categories=["bottle"])) == []


def test_depth_near_mask_keeps_a_square_neighbourhood_of_the_mask():
    from fgcore.views import depth_near_mask

    d = np.full((9, 9), 0.5, np.float32)
    m = np.zeros((9, 9), bool)
    m[4, 4] = True
    out = depth_near_mask(d, m, 2)
    assert np.array_equal(out > 0, np.pad(np.ones((5, 5), bool), 2)) and d.min() == 0.5  # input untouched
    assert np.array_equal(depth_near_mask(d, m, 0) > 0, m)


def test_depth_margin_keeps_what_readers_of_the_mask_read(tmp_path):
    """With a margin the recording keeps the masked depth (so partial clouds) bit for bit, zero
    far from the mask, and says so in its metadata; the in-memory views are not modified."""
    from mcap.reader import make_reader

    from fgcore.views import RECORDING_METADATA

    views = _views(2)
    for v in views:
        v.mask[:] = False
        v.mask[20:30, 30:40] = True
    before = [v.depth.copy() for v in views]
    write_views(tmp_path / "m.mcap", views, depth_margin_px=3)
    back = list(read_views(tmp_path / "m.mcap"))
    for a, b, d0 in zip(views, back, before):
        assert np.array_equal(a.depth, d0)
        assert np.array_equal(a.partial_cloud(), b.partial_cloud())
        assert np.array_equal(b.depth[17:33, 27:43], a.depth[17:33, 27:43])
        assert not b.depth[:17].any() and not b.depth[:, 44:].any()
    with open(tmp_path / "m.mcap", "rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert meta[RECORDING_METADATA]["depth_region"] == "mask+3px"
