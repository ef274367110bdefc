"""The Python API for a robot's own process: load a bundle once, then grasps for each new frame.

::

    from fgcore import GraspPredictor

    predictor = GraspPredictor.load("artifacts", "mug")      # networks and the source, once
    grasps = predictor.predict(depth, K)                      # depth (H, W) m, K (3, 3)
    best = grasps.T_cam_gripper[0]                            # (4, 4), OpenCV camera frame
    grasps.to_parquet("grasps.parquet")                       # or .to_acronym_h5 / .to_contact_graspnet_npz / .to_ros2_mcap

Frames: ``T_cam_gripper`` maps the gripper frame (ACRONYM's Franka hand: +z approach, fingers
closing along x, origin at the hand base) into the OpenCV camera frame (x right, y down, z
forward); ``T_world_gripper`` into the world (the given ``T_world_cam``, else the fitted table:
z up, z = 0 on the table); ``T_obj_gripper`` into the estimated canonical object frame.
``funcgrasp predict`` calls the same object, so both give the same grasps for the same frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgcore import artifacts as fg_artifacts
from fgcore import gripper
from fgcore.config import rng as make_rng
from fgcore.errors import FuncGraspError
from fgcore.grasps import write_grasps
from fgcore.lazy import lazy
from fgcore.predict.bundle import Bundle, load_models
from fgcore.predict.core import PredictResult, predict
from fgcore.predict.frame import Observation, ObservedView, observe_arrays
from fgcore.predict.ros2 import write_ros2_grasps
from fgcore.predict.settings import Settings, settings_for

h5py = lazy("h5py")


@dataclass
class Grasps:
    """Ranked grasps of one frame (index 0 = the best; N may be 0).

    T_cam_gripper, T_world_gripper, T_obj_gripper : (N, 4, 4) (see the module docstring).
    width : (N,) opening at the contacts (m). score : (N,) confidence in [0, 1].
    rank : (N,) 0..N-1. contact_cam : (N, 3) the left finger's contact point, camera frame (m).
    result : the full ``PredictResult`` (completed mesh, pose, timings, counts).
    """

    T_cam_gripper: np.ndarray
    T_world_gripper: np.ndarray
    T_obj_gripper: np.ndarray
    width: np.ndarray
    score: np.ndarray
    rank: np.ndarray
    contact_cam: np.ndarray
    result: PredictResult

    def __len__(self) -> int:
        return len(self.width)

    @classmethod
    def from_result(cls, result: PredictResult) -> Grasps:
        T_obj, T_cam, w = result.poses()
        t = result.grasps
        score = t.column("confidence").to_numpy(zero_copy_only=False).astype(np.float64) if t.num_rows else np.zeros(0)
        contact = gripper.contacts(T_cam, w)[:, 0] if len(w) else np.zeros((0, 3))
        return cls(T_cam, np.asarray(result.T_world_gripper).reshape(-1, 4, 4), T_obj, w, score,
                   np.arange(len(w)), contact, result)

    def to_parquet(self, path: str | Path) -> Path:
        """``grasps/v1`` Parquet (the CLI's grasps.parquet), atomically."""
        write_grasps(self.result.grasps, path)
        return Path(path)

    def to_acronym_h5(self, path: str | Path, mesh_file: str = "mesh.ply") -> Path:
        """ACRONYM-style h5: ``grasps/transforms`` (N, 4, 4) in the estimated object frame (the
        completed mesh, written beside as ``mesh_file``), ``grasps/qualities/funcgrasp/confidence``,
        ``grasps/width``, ``grasps/T_cam_gripper``, ``object/file``, ``object/scale`` 1 (metres),
        ``gripper/type`` and ``gripper/configuration`` (the active gripper, its half stroke).
        No FleX quality is claimed. Atomic."""
        path = Path(path)
        with fg_artifacts.atomic_path(path.parent / mesh_file) as tmp:
            self.result.mesh.export(tmp, file_type=Path(mesh_file).suffix[1:] or "ply")
        with fg_artifacts.atomic_path(path) as tmp:
            with h5py.File(tmp, "w", track_order=True) as h5:
                h5.create_dataset("grasps/transforms", data=self.T_obj_gripper)
                h5.create_dataset("grasps/qualities/funcgrasp/confidence", data=self.score)
                h5.create_dataset("grasps/width", data=self.width)
                h5.create_dataset("grasps/T_cam_gripper", data=self.T_cam_gripper)
                h5.create_dataset("object/file", data=mesh_file, dtype=h5py.string_dtype())
                h5.create_dataset("object/scale", data=1.0)
                h5.create_dataset("object/T_cam_obj", data=self.result.T_cam_obj)
                h5.create_dataset("gripper/type", data=gripper.h5_type(), dtype=h5py.string_dtype())
                h5.create_dataset("gripper/configuration", data=np.array([0.5 * gripper.MAX_WIDTH]))
        return path

    def to_contact_graspnet_npz(self, path: str | Path) -> Path:
        """Contact-GraspNet's result layout as plain arrays (no pickled dicts: it loads with
        ``allow_pickle=False``): ``pred_grasps_cam`` (N, 4, 4), ``scores`` (N,), ``contact_pts``
        (N, 3) camera frame, ``gripper_openings`` (N,). Atomic."""
        path = Path(path)
        with fg_artifacts.atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, pred_grasps_cam=self.T_cam_gripper, scores=self.score, contact_pts=self.contact_cam,
                         gripper_openings=self.width)
        return path


    def to_ros2_mcap(self, path: str | Path, frame: str = "camera", stamp_ns: int = 0) -> Path:
        """ROS 2 messages in an MCAP (``fgcore.predict.ros2``): ``/grasps`` PoseArray,
        ``/grasp_markers`` MarkerArray (wire grippers), ``/grasp_scores`` Float64MultiArray, in
        the camera frame (``frame="camera"``, OpenCV axes) or the world frame (``"world"``). Atomic."""
        if frame not in ("camera", "world"):
            raise FuncGraspError(f"frame: expected 'camera' or 'world', got {frame!r}")
        T = self.T_cam_gripper if frame == "camera" else self.T_world_gripper
        return write_ros2_grasps(path, T, self.width, self.score, frame_id=frame, stamp_ns=stamp_ns)


class GraspPredictor:
    """Grasps for new frames of one category; the bundle's networks and source are loaded once
    (``load``) and reused by every ``predict`` call in this process."""

    def __init__(self, bundle: Bundle, category: str, settings: Settings, runner=None) -> None:
        settings.base.category(category)
        bundle.require(category)
        self.bundle, self.category, self.settings, self.runner = bundle, category, settings, runner

    @classmethod
    def load(cls, bundle: str | Path = "artifacts", category: str = "mug", params: str | Path | None = "params.yaml",
             seed: int | None = None, runner=None) -> GraspPredictor:
        """A predictor for ``category`` from a bundle folder (the artifacts/ layout of ``dvc repro``).

        params : a params.yaml (sections base, predict, transfer, sim, infer_geometry); None, or
        the default name when no such file exists, uses the defaults. seed : overrides base.seed.
        """
        settings = settings_for(params, seed)
        if not Path(bundle).is_dir():
            raise FuncGraspError(f"{bundle}: bundle folder not found (run `dvc repro` or pass --bundle)")
        self = cls(Bundle(Path(bundle)), category, settings, runner)
        load_models(self.bundle, category, settings)  # warm: the first frame does not pay for it
        return self

    def predict(self, depth: np.ndarray, K: np.ndarray, mask: np.ndarray | None = None, T_world_cam: np.ndarray | None = None,
                dist_coeffs=None, *, view_id: str = "frame", progress: bool = False) -> Grasps:
        """Grasps for one depth frame.

        depth : (H, W) metres, 0 or NaN = no return. K : (3, 3) pinhole matrix (pixel centres at
        integer coordinates). mask : (H, W), non-zero = the object (default: segmented from the
        table). T_world_cam : (4, 4) rigid (default: the fitted table frame). dist_coeffs :
        plumb_bob k1, k2, p1, p2[, k3] (default none): depth and mask are undistorted first.
        """
        ov = observe_arrays(depth, K, self.settings.predict, mask=mask, T_world_cam=T_world_cam, dist_coeffs=dist_coeffs,
                            seed=self.settings.base.seed, view_id=view_id, where=f"frame {view_id}")
        return self.predict_observation(ov, progress=progress)

    def predict_observation(self, obs: Observation | ObservedView, *, progress: bool = False) -> Grasps:
        """Grasps for an ``Observation`` (files or an MCAP recording) or a loaded ``ObservedView``."""
        rng = make_rng(self.settings.base, "predict", self.category)  # per frame: the same frame gives the same grasps
        result = predict(obs, self.category, self.bundle, self.settings, rng, runner=self.runner, progress=progress)
        return Grasps.from_result(result)
