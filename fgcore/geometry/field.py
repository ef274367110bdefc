"""``ShapeField``: the completed shape of one object as occupancy + feature grids.

Grids cover the normalised canonical cube [-0.5, 0.5]^3 (``x_norm = x_canon / scale``, voxel
centres as in ``fgcore.geometry.tsdf.voxel_centres``); the methods take *metric canonical* points
and interpolate trilinearly (``torch.nn.functional.grid_sample``, differentiable in the points):

- ``occupancy(p)`` (N,) in [0, 1]: trilinear interpolation of the occupancy *probability* grid,
  zero outside the cube;
- ``features(p)`` (N, 16): trilinear interpolation of the feature grid (border-clamped);
- ``confidence(p)`` (N,): ``|d occupancy / d p|`` (1/m), the paper's shape confidence.

A field is built from a view with the trained models (``from_view``), from a known mesh by
rendering it with its true pose (``from_mesh``), or loaded from an ``.npz`` (``load``) written by
``save`` (keys: occupancy (R,R,R) float32, features (16,R,R,R) float16, scale, T_cam_obj (4,4),
T_cam_obj_true (4,4) or NaN, scale_true or NaN).
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np
import torch

from fgcore.artifacts import atomic_path
from fgcore.errors import ArtifactError
from fgcore.geometry import mise as mise_mod
from fgcore.geometry.completion import complete
from fgcore.geometry.data import DEFAULT_K
from fgcore.geometry.pose import BadViewError, check_cloud, estimate_pose
from fgcore.geometry.synth import render_table_view
from fgcore.geometry.tsdf import fuse, tsdf_volume


def write_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """A deflate-compressed ``.npz`` with fixed zip timestamps (byte-identical for equal arrays), atomic."""
    with atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for name, arr in arrays.items():
                buf = io.BytesIO()
                np.lib.format.write_array(buf, np.asarray(arr), allow_pickle=False)
                info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                zf.writestr(info, buf.getvalue())


def _as_points(points) -> torch.Tensor:
    p = points if isinstance(points, torch.Tensor) else torch.as_tensor(np.asarray(points, np.float32))
    return p.reshape(-1, 3).float()


class ShapeField:
    """Occupancy (R, R, R) and features (C, R, R, R) over the normalised cube, with a pose.

    Attributes
    ----------
    occupancy_grid : (R, R, R) float32 torch tensor of probabilities, indexed [x, y, z].
    feature_grid : (C, R, R, R) float32 torch tensor.
    scale : float, bbox diagonal s (m) used to normalise (the estimated one for views).
    T_cam_obj : (4, 4) float64, estimated metric canonical -> camera (identity for meshes).
    T_cam_obj_true, scale_true : the true pose and scale when known (else None).
    """

    def __init__(self, occupancy_grid, feature_grid, scale: float, T_cam_obj: np.ndarray | None = None,
                 T_cam_obj_true: np.ndarray | None = None, scale_true: float | None = None):
        self.occupancy_grid = torch.as_tensor(np.asarray(occupancy_grid, np.float32))
        self.feature_grid = torch.as_tensor(np.asarray(feature_grid, np.float32))
        self.scale = float(scale)
        self.T_cam_obj = np.eye(4) if T_cam_obj is None else np.asarray(T_cam_obj, np.float64)
        self.T_cam_obj_true = None if T_cam_obj_true is None else np.asarray(T_cam_obj_true, np.float64)
        self.scale_true = None if scale_true is None else float(scale_true)

    @property
    def resolution(self) -> int:
        return int(self.occupancy_grid.shape[0])

    def _sample(self, grid: torch.Tensor, points_canon, padding: str) -> torch.Tensor:
        """(C, R, R, R) grid at (N, 3) metric canonical points -> (N, C), differentiable in points."""
        p = _as_points(points_canon)
        g = (2.0 / self.scale) * p  # [-0.5, 0.5] normalised -> [-1, 1]
        g = g[:, [2, 1, 0]].reshape(1, 1, 1, -1, 3)  # grid_sample wants (x=W=z, y=H=y, z=D=x)
        out = torch.nn.functional.grid_sample(grid[None], g, mode="bilinear", padding_mode=padding, align_corners=False)
        return out.reshape(grid.shape[0], -1).T

    def occupancy(self, points_canon) -> torch.Tensor:
        """(N, 3) metric canonical points -> (N,) occupancy probability (0 outside the cube)."""
        return self._sample(self.occupancy_grid[None], points_canon, "zeros")[:, 0]

    def features(self, points_canon) -> torch.Tensor:
        """(N, 3) metric canonical points -> (N, C) trilinear features (border-clamped)."""
        return self._sample(self.feature_grid, points_canon, "border")

    def confidence(self, points_canon) -> torch.Tensor:
        """(N, 3) metric canonical points -> (N,) |d occupancy / d p| (1/m), detached."""
        p = _as_points(points_canon).detach().clone().requires_grad_(True)
        (grad,) = torch.autograd.grad(self.occupancy(p).sum(), p)
        return grad.norm(dim=1).detach()

    # -- meshes -----------------------------------------------------------------------------
    def mesh(self, base_res: int = 16, steps: int = 2, threshold: float = 0.5):
        """MISE mesh of ``{occupancy = threshold}`` in the metric canonical frame (trimesh)."""
        with torch.no_grad():
            fn = lambda x: self.occupancy(x * self.scale).numpy()  # noqa: E731 - normalised cube
            return mise_mod.mise_mesh(fn, base_res, steps, threshold, half=0.5, scale=self.scale)

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_volume(cls, volume: np.ndarray, completion_model, scale: float, T_cam_obj=None, **kw) -> "ShapeField":
        """Complete a (2, R, R, R) TSDF volume with the trained ``CompletionNet``."""
        occ, feat = complete(completion_model, volume)
        return cls(occ, feat, scale, T_cam_obj, **kw)

    @classmethod
    def from_view(cls, view, pose_model, completion_model, *, n_points: int = 256, min_points: int = 50,
                  res: int = 32, trunc_voxels: float = 3.0) -> "ShapeField":
        """Pose estimate on ``view.partial_cloud()``, TSDF in that frame, completion.

        Raises ``FuncGraspError`` naming the view for an empty mask, too few points or NaNs.
        """
        name = f"view {getattr(view, 'view_id', '?')}"
        if view.mask is None or not np.asarray(view.mask).any():
            raise BadViewError(f"{name}: empty object mask", "empty mask")
        depth = np.asarray(view.depth)
        if np.isnan(depth[np.asarray(view.mask)]).any():
            raise BadViewError(f"{name}: NaN depth inside the object mask", "NaN")
        cloud = check_cloud(view.partial_cloud(), min_points, name)
        T, s = estimate_pose(pose_model, cloud, n_points)
        if not (np.isfinite(T).all() and np.isfinite(s) and s > 0):
            raise BadViewError(f"{name}: pose estimate is not finite", "pose not finite")
        vol = tsdf_volume(depth, view.mask, view.K, T, s, res, trunc_voxels)
        T_true = getattr(view, "T_cam_obj", None)
        return cls.from_volume(vol, completion_model, s, T, T_cam_obj_true=T_true)

    @classmethod
    def from_mesh(cls, mesh, completion_model, rng: np.random.Generator, *, n_views: int = 1,
                  res: int = 32, trunc_voxels: float = 3.0, K: np.ndarray | None = None, width: int = 640,
                  height: int = 480) -> "ShapeField":
        """Render ``n_views`` table-top views of a canonical ``mesh`` (e.g. the source object) with
        the render stage's default camera (``K`` None), build the TSDFs with the *true* pose and
        scale, fuse them and complete."""
        s = float(np.linalg.norm(mesh.extents))
        K = DEFAULT_K if K is None else K
        vols = []
        for _ in range(n_views):
            v = render_table_view(mesh, rng, K=K, width=width, height=height, distance=(0.5, 0.95), elevation_deg=(20.0, 65.0))
            vols.append(tsdf_volume(v.depth, v.mask, v.K, v.T_cam_obj, s, res, trunc_voxels))
        return cls.from_volume(fuse(vols), completion_model, s, np.eye(4), T_cam_obj_true=np.eye(4), scale_true=s)

    # -- persistence ----------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write the grids and poses as a compressed ``.npz`` (atomic)."""
        nan44 = np.full((4, 4), np.nan)
        write_npz(path, {"occupancy": self.occupancy_grid.numpy().astype(np.float32),
                         "features": self.feature_grid.numpy().astype(np.float16),
                         "scale": np.float64(self.scale), "T_cam_obj": self.T_cam_obj,
                         "T_cam_obj_true": self.T_cam_obj_true if self.T_cam_obj_true is not None else nan44,
                         "scale_true": np.float64(self.scale_true if self.scale_true is not None else np.nan)})

    @classmethod
    def load(cls, path: str | Path) -> "ShapeField":
        """Read a field written by ``save``; a missing or malformed file is an ``ArtifactError``."""
        path = Path(path)
        try:
            with np.load(path) as z:
                Tt, st = z["T_cam_obj_true"], float(z["scale_true"])
                return cls(z["occupancy"], z["features"].astype(np.float32), float(z["scale"]), z["T_cam_obj"],
                           None if np.isnan(Tt).any() else Tt, None if np.isnan(st) else st)
        except FileNotFoundError:
            raise ArtifactError(f"{path}: shape field not found") from None
        except (KeyError, ValueError, OSError) as exc:
            raise ArtifactError(f"{path}: not a shape field .npz ({type(exc).__name__})") from None
