"""A user's single RGB-D observation: depth, intrinsics, mask, table plane and segmentation.

Depth is a 16-bit PNG in millimetres or a float32/float64 ``.npy`` in metres (0 or NaN = no
return); intrinsics are JSON ``{fx, fy, cx, cy, width, height}``; an optional mask is a PNG
(non-zero = object). Without a mask the object is segmented from the table as the paper does with
PCL: RANSAC plane fit (open3d ``segment_plane``), points above the plane, Euclidean clustering
(open3d DBSCAN), the cluster nearest the image centre. Without ``T_world_cam`` the world frame is
the table: z along the plane normal towards the camera, origin on the plane below the object.
Camera frame: OpenCV (x right, y down, z forward).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgcore.config import check
from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy
from fgcore.transforms import invert, make_transform

Image = lazy("PIL.Image")
o3d = lazy("open3d")


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the depth image (pixels; OpenCV convention: integer pixel
    coordinates are pixel centres, (0, 0) the centre of the top-left pixel) and optional lens
    distortion ``D`` (plumb_bob / Brown-Conrady: k1, k2, p1, p2[, k3], as ROS ``CameraInfo`` and
    Foxglove ``CameraCalibration`` carry it; empty = none)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    D: tuple[float, ...] = ()

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def load_intrinsics(path: str | Path) -> Intrinsics:
    """Read intrinsics JSON; a missing file, key or a non-positive value names file and key."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise FuncGraspError(f"{path}: intrinsics file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise FuncGraspError(f"{path}: not valid JSON") from None
    if not isinstance(data, dict):
        raise FuncGraspError(f"{path}: expected a JSON object with fx, fy, cx, cy, width, height")
    values = {}
    for key in ("fx", "fy", "cx", "cy", "width", "height"):
        if key not in data:
            raise FuncGraspError(f"{path}: missing key {key!r}")
        v = data[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
            raise FuncGraspError(f"{path}: key {key!r} must be a positive number, got {v!r}")
        values[key] = v
    for key in ("width", "height"):
        if float(values[key]) != int(values[key]):
            raise FuncGraspError(f"{path}: key {key!r} must be an integer, got {values[key]!r}")
    D = data.get("D", [])
    if not isinstance(D, list) or len(D) not in (0, 4, 5, 8) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x) for x in D):
        raise FuncGraspError(f"{path}: key 'D' must be a list of 4, 5 or 8 distortion numbers (k1, k2, p1, p2[, k3, ...]), got {D!r}")
    return Intrinsics(float(values["fx"]), float(values["fy"]), float(values["cx"]), float(values["cy"]), int(values["width"]),
                      int(values["height"]), tuple(float(x) for x in D))


def load_depth(path: str | Path, png_scale: float = 0.001) -> np.ndarray:
    """Read a depth image -> (H, W) float32 metres with 0 for no return.

    ``.png``: 16-bit, ``png_scale`` metres per unit (default millimetres). ``.npy``: float,
    metres. All-zero/NaN depth is an error.
    """
    path = Path(path)
    if not path.is_file():
        raise FuncGraspError(f"{path}: depth file not found")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            depth = np.load(path, allow_pickle=False)
        except Exception:
            raise FuncGraspError(f"{path}: not a readable .npy array") from None
        if depth.ndim != 2 or not np.issubdtype(depth.dtype, np.floating):
            raise FuncGraspError(f"{path}: expected a 2-D float array in metres, got {depth.dtype} {depth.shape}")
        depth = depth.astype(np.float32)
    elif suffix == ".png":
        try:
            with Image.open(path) as im:
                arr = np.array(im)
        except Exception:
            raise FuncGraspError(f"{path}: not a readable PNG") from None
        if arr.ndim != 2 or arr.dtype != np.uint16:
            raise FuncGraspError(f"{path}: expected a 16-bit single-channel PNG in millimetres, got {arr.dtype} {arr.shape}")
        depth = (arr.astype(np.float64) * png_scale).astype(np.float32) if png_scale != 0.001 else arr.astype(np.float32) / 1000.0
    else:
        raise FuncGraspError(f"{path}: unsupported depth format {suffix!r} (use .png in mm or .npy in m)")
    depth = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float32)
    if not (depth > 0).any():
        raise FuncGraspError(f"{path}: depth has no valid pixel (all zero or NaN)")
    return depth


def load_cgn_npz(path: str | Path, segment_id: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Read a Contact-GraspNet style input ``.npz`` -> (depth (H, W) float32 m, K (3, 3), mask
    (H, W) bool or None).

    Keys: ``depth`` (H, W) metres (0/NaN = no return), ``K`` (3, 3) or 9 numbers, optional
    ``segmap`` (H, W) integer instance ids (0 = background); ``rgb`` and others are ignored.
    The mask is ``segmap == segment_id``; without ``segment_id`` a segmap holding exactly one
    instance id selects it, more than one is an error naming them; no segmap: None (segmented
    from the table). Loaded with ``allow_pickle=False`` (Contact-GraspNet's pickled ``.npy``
    dicts are refused: convert them with ``np.savez``).
    """
    path = Path(path)
    if not path.is_file():
        raise FuncGraspError(f"{path}: npz file not found")
    try:
        data = np.load(path, allow_pickle=False)
        arrays = {k: data[k] for k in data.files}
    except Exception:
        raise FuncGraspError(f"{path}: not a readable .npz of plain arrays (pickled objects are not loaded)") from None
    for key in ("depth", "K"):
        if key not in arrays:
            raise FuncGraspError(f"{path}: missing key {key!r} (Contact-GraspNet layout: depth, K[, segmap, rgb])")
    depth = arrays["depth"]
    if depth.ndim != 2 or not np.issubdtype(depth.dtype, np.number):
        raise FuncGraspError(f"{path}: depth must be an (H, W) array in metres, got {depth.dtype} {depth.shape}")
    if np.issubdtype(depth.dtype, np.integer):
        raise FuncGraspError(f"{path}: depth is integer ({depth.dtype}); Contact-GraspNet's npz depth is float metres")
    K = np.asarray(arrays["K"], dtype=np.float64)
    if K.size != 9:
        raise FuncGraspError(f"{path}: K must be 3x3, got shape {K.shape}")
    mask = None
    if "segmap" in arrays:
        seg = np.asarray(arrays["segmap"])
        if seg.shape != depth.shape:
            raise FuncGraspError(f"{path}: segmap is {seg.shape[1]}x{seg.shape[0]} but depth is {depth.shape[1]}x{depth.shape[0]}")
        ids = [int(i) for i in np.unique(seg) if i != 0]
        if segment_id is None:
            if len(ids) != 1:
                raise FuncGraspError(f"{path}: segmap holds instance ids {ids}; choose one with --segment-id")
            segment_id = ids[0]
        if int(segment_id) not in ids:
            raise FuncGraspError(f"{path}: segment id {segment_id} is not in the segmap (ids {ids})")
        mask = seg == int(segment_id)
    elif segment_id is not None:
        raise FuncGraspError(f"{path}: --segment-id given but the npz has no 'segmap'")
    depth = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float32)
    return depth, K.reshape(3, 3), mask


def load_mask(path: str | Path, shape: tuple[int, int]) -> np.ndarray:
    """Read a mask PNG (non-zero = object) -> (H, W) bool; its size must equal ``shape``."""
    path = Path(path)
    try:
        with Image.open(path) as im:
            arr = np.array(im)
    except FileNotFoundError:
        raise FuncGraspError(f"{path}: mask file not found") from None
    except Exception:
        raise FuncGraspError(f"{path}: not a readable PNG") from None
    if arr.ndim == 3:
        arr = arr[..., 0]
    if arr.shape != tuple(shape):
        raise FuncGraspError(f"{path}: mask is {arr.shape[1]}x{arr.shape[0]} but depth is {shape[1]}x{shape[0]}")
    return arr > 0


MIN_FOCAL_PER_PIXEL = 0.05
"""fx, fy below this many image widths/heights means a field of view over 170 degrees: not a
depth camera (a focal length in metres, or a typo)."""
MAX_FOCAL_PER_PIXEL = 60.0
"""... and above this many, under 1 degree."""
DEPTH_RANGE = (0.05, 20.0)
"""Plausible median depth (m) of a table-top frame; outside it the units are wrong (mm in a
``.npy``, km) or the frame is garbage."""


def check_focal(K: np.ndarray, shape: tuple[int, int], name: str) -> None:
    """``K``'s focal lengths must give a field of view between about 1 and 170 degrees."""
    h, w = shape
    for key, f, size in (("fx", K[0, 0], w), ("fy", K[1, 1], h)):
        if not (MIN_FOCAL_PER_PIXEL * size <= f <= MAX_FOCAL_PER_PIXEL * size):
            raise FuncGraspError(f"{name}: {key} = {f:g} px is not a camera's focal length for a {w}x{h} image "
                                 f"(expected {MIN_FOCAL_PER_PIXEL * size:g}-{MAX_FOCAL_PER_PIXEL * size:g} px)")


def check_intrinsics(depth: np.ndarray, intr: Intrinsics, name: str = "intrinsics") -> None:
    """The image size in the intrinsics must match the depth image; plausible focal lengths."""
    h, w = depth.shape
    if (intr.width, intr.height) != (w, h):
        raise FuncGraspError(f"{name}: width x height {intr.width}x{intr.height} does not match the depth image {w}x{h}")
    if not (0 <= intr.cx <= w and 0 <= intr.cy <= h):
        raise FuncGraspError(f"{name}: principal point ({intr.cx}, {intr.cy}) lies outside the {w}x{h} image")
    check_focal(intr.K, depth.shape, name)


def check_depth_range(depth: np.ndarray, name: str) -> None:
    """The median valid depth (m) must be table-top plausible (``DEPTH_RANGE``)."""
    valid = depth[depth > 0]
    med = float(np.median(valid)) if valid.size else 0.0
    lo, hi = DEPTH_RANGE
    if not (lo <= med <= hi):
        raise FuncGraspError(f"{name}: median depth {med:.4g} m is not a table-top scene (expected {lo}-{hi} m; "
                             "a .npy must hold metres, a PNG millimetres)")


def distort_points(x: np.ndarray, y: np.ndarray, D) -> tuple[np.ndarray, np.ndarray]:
    """Normalised undistorted image coordinates -> distorted ones (plumb_bob / Brown-Conrady:
    k1, k2, p1, p2[, k3[, k4, k5, k6]] as OpenCV's rational model with k4..k6 = 0 unless given)."""
    d = list(D) + [0.0] * (8 - len(D))
    k1, k2, p1, p2, k3, k4, k5, k6 = d
    r2 = x * x + y * y
    radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return xd, yd


def undistort(depth: np.ndarray, K: np.ndarray, D, mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """(H, W) depth (m) and optional mask of a distorted camera -> the same views as an ideal
    pinhole camera with the same ``K``: each output pixel takes the nearest input pixel its ray
    hits through the lens (nearest neighbour, so depth is never blended across an edge; depth is
    z along the optical axis, which distortion does not change). Pixels whose ray leaves the
    image get no return (0)."""
    if not len(D) or not np.any(np.asarray(D, float)):
        return depth, mask
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    xd, yd = distort_points((u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], D)
    us, vs = np.rint(xd * K[0, 0] + K[0, 2]).astype(np.int64), np.rint(yd * K[1, 1] + K[1, 2]).astype(np.int64)
    inside = (us >= 0) & (us < w) & (vs >= 0) & (vs < h)
    us, vs = np.clip(us, 0, w - 1), np.clip(vs, 0, h - 1)
    out = np.where(inside, depth[vs, us], 0).astype(depth.dtype)
    return out, (None if mask is None else np.where(inside, np.asarray(mask, bool)[vs, us], False))


def back_project(depth: np.ndarray, K: np.ndarray, mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) depth (m) -> ((N, 3) float64 camera-frame points, (N, 2) int pixel rows/cols)."""
    valid = depth > 0
    if mask is not None:
        valid &= mask
    v, u = np.nonzero(valid)
    z = depth[v, u].astype(np.float64)
    x = (u + 0.0 - K[0, 2]) * z / K[0, 0]
    y = (v + 0.0 - K[1, 2]) * z / K[1, 1]
    return np.stack([x, y, z], axis=1), np.stack([v, u], axis=1)


@dataclass(frozen=True)
class SegmentConfig:
    """Table-top segmentation settings."""

    plane_distance: float = 0.008
    """RANSAC inlier distance (m) of the table plane."""
    min_height: float = 0.006
    """Object points lie at least this far (m) above the plane."""
    max_height: float = 0.45
    """... and at most this far."""
    cluster_eps: float = 0.015
    """DBSCAN neighbourhood (m) for Euclidean clustering."""
    min_cluster_points: int = 30
    """Smallest cluster kept."""
    min_mask_pixels: int = 150
    """A mask (given or found) with fewer pixels is an error."""
    voxel: float = 0.004
    """Voxel size (m) for the plane fit and clustering."""

    def validate(self) -> None:
        for key in ("plane_distance", "cluster_eps", "voxel"):
            check(getattr(self, key) > 0, key, "must be > 0 (m)")
        check(0 <= self.min_height < self.max_height, "min_height", "must be >= 0 and below max_height")
        check(self.min_cluster_points >= 1, "min_cluster_points", "must be >= 1")
        check(self.min_mask_pixels >= 1, "min_mask_pixels", "must be >= 1")


def fit_table_plane(points: np.ndarray, cfg: SegmentConfig, seed: int = 0) -> tuple[np.ndarray, float]:
    """RANSAC plane through (N, 3) camera-frame points -> (unit normal towards the camera, offset d).

    Points x on the plane satisfy n . x + d = 0; n . x + d > 0 is the camera's side (above).
    """
    o3d.utility.random.seed(int(seed))
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pcd = pcd.voxel_down_sample(cfg.voxel)
    if len(pcd.points) < 50:
        raise FuncGraspError("observation: too few valid depth points to find the table")
    (a, b, c, d), inliers = pcd.segment_plane(cfg.plane_distance, 3, 500)
    n = np.array([a, b, c], dtype=np.float64)
    norm = np.linalg.norm(n)
    n, d = n / norm, d / norm
    if d < 0:  # the camera centre (origin) must be on the positive side
        n, d = -n, -d
    return n, float(d)


def segment_object(depth: np.ndarray, K: np.ndarray, cfg: SegmentConfig, seed: int = 0) -> tuple[np.ndarray, np.ndarray, float]:
    """Find the object on the table -> ((H, W) bool mask, plane normal (3,), plane offset d)."""
    pts, pix = back_project(depth, K)
    n, d = fit_table_plane(pts, cfg, seed)
    height = pts @ n + d
    above = (height > cfg.min_height) & (height < cfg.max_height)
    if above.sum() < cfg.min_cluster_points:
        raise FuncGraspError("observation: no object found on the table (no points above the plane)")
    cand, cand_pix = pts[above], pix[above]
    # cluster a voxel-downsampled copy, then give every candidate point the label of its voxel
    keys = np.floor(cand / cfg.voxel).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cand[first]))
    labels = np.asarray(pcd.cluster_dbscan(cfg.cluster_eps, max(3, cfg.min_cluster_points // 10)))[inverse.reshape(-1)]
    best, best_score = None, np.inf
    h, w = depth.shape
    for lab in np.unique(labels[labels >= 0]):
        members = labels == lab
        if members.sum() < cfg.min_cluster_points:
            continue
        centre = cand_pix[members].mean(axis=0)
        score = np.hypot(centre[0] - h / 2, centre[1] - w / 2)
        if score < best_score:
            best, best_score = lab, score
    if best is None:
        raise FuncGraspError("observation: no object found on the table (no cluster large enough)")
    mask = np.zeros(depth.shape, dtype=bool)
    sel = cand_pix[labels == best]
    mask[sel[:, 0], sel[:, 1]] = True
    return mask, n, d


def table_frame(normal: np.ndarray, d: float, object_points: np.ndarray) -> np.ndarray:
    """T_world_cam with world z = the table normal (up) and origin on the plane below the object."""
    z = np.asarray(normal, dtype=np.float64)
    centroid = object_points.mean(axis=0)
    origin = centroid - (centroid @ z + d) * z
    x = np.array([0.0, 0.0, 1.0]) - z[2] * z  # camera forward projected on the table
    if np.linalg.norm(x) < 1e-6:
        x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T_cam_world = make_transform(np.stack([x, y, z], axis=1), origin)
    return invert(T_cam_world)
