"""``funcgrasp predict``: dense grasps for a user's own depth frame or MCAP recording.

The observation is either files (a depth image: 16-bit PNG in mm or float ``.npy`` in m, an
intrinsics JSON, an optional mask PNG, an optional ``T_world_cam`` as JSON 4x4 or ``.npy``) or one
view of an MCAP camera recording (``fgcore.views.read_views``: topic prefix or explicit topics,
world frame name, view index or log time). Then:

1. **observation** -> a ``fgcore.views.View``: without a mask the object is segmented from the
   table (``fgcore.observation.segment_object``: RANSAC plane + DBSCAN); without ``T_world_cam``
   the world frame is the fitted table (``table_frame``: z up the plane normal, origin on the
   plane below the object);
2. **shape**: ``ShapeField.from_view`` with the category's trained pose and completion networks
   -> the completed mesh (MISE) in the *estimated* metric canonical object frame;
3. **transfer**: ``fgcore.transfer.pipeline.transfer_target`` from the category's source NSGF
   (prepared once per process and cached): primitive correspondences, simulator filtering on the
   completed mesh, fine-tuning, dense inference;
4. **table check**: grasps whose gripper box model goes below the observed table (world z = 0)
   are dropped, the rest keep their order (the verified top grasps first, then by confidence,
   the network's own grasps before the re-aimed ones, ``InferConfig.reaim``) and are renumbered;
5. outputs: ``grasps/v1`` with ``T_obj_gripper`` (estimated canonical frame) and
   ``T_cam_gripper`` (OpenCV camera frame), plus ``T_world_gripper = T_world_cam @ T_cam_gripper``
   as an (N, 4, 4) array in ``PredictResult``.

Frames: ``T_a_b`` maps points in b into a; camera frame OpenCV (x right, y down, z forward).
Trained artifacts come from ``artifacts/`` or a bundle folder with the same layout
(``Bundle``); a missing one is a one-line error naming the file and its ``dvc repro`` target.

Modules by concern: ``settings`` (params), ``frame`` (observation -> view), ``bundle`` (trained
artifacts and models), ``core`` (``predict``), ``outputs`` (files), ``api`` (``GraspPredictor``:
load once, predict per frame). Their public names are
re-exported here.
"""

from __future__ import annotations

from fgcore.predict.api import GraspPredictor, Grasps
from fgcore.predict.bundle import Bundle, Models, load_models
from fgcore.predict.core import PredictResult, below_table, decimate, predict
from fgcore.predict.frame import Observation, ObservedView, load_T_world_cam, observe, observe_arrays
from fgcore.predict.outputs import check_out_dir, format_summary, save_best_png, summary, write_outputs, write_scene
from fgcore.predict.settings import PredictConfig, Settings, load_settings

__all__ = [
    "GraspPredictor", "Grasps", "observe_arrays", "Bundle", "Models", "load_models", "PredictResult", "below_table", "decimate", "predict", "Observation",
    "ObservedView", "load_T_world_cam", "observe", "check_out_dir", "format_summary", "save_best_png", "summary",
    "write_outputs", "write_scene", "PredictConfig", "Settings", "load_settings",
]
