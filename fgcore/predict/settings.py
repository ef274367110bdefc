"""What ``predict`` reads from a params file: ``PredictConfig`` and the ``Settings`` bundle."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fgcore import gripper
from fgcore.config import check, from_dict, load_base, load_params
from fgcore.errors import FuncGraspError
from fgcore.geometry.config import InferGeometryConfig
from fgcore.lazy import lazy
from fgcore.observation import SegmentConfig
from fgcore.sim.config import DECOMPOSITION_EFFORTS, SimConfig

transfer_pipeline = lazy("fgcore.transfer.pipeline")


@dataclass(frozen=True)
class PredictConfig:
    """Settings of ``predict`` that are not the transfer/sim/infer_geometry sections' own.

    Loaded from an optional ``predict`` section of params.yaml (``load_predict_config``).
    """

    segment: SegmentConfig = field(default_factory=SegmentConfig)
    """Table-top segmentation and the minimum mask size (``segment.min_mask_pixels``)."""
    min_points: int = 50
    """Fewest valid depth points inside the mask given to the pose estimator."""
    table_clearance: float = 0.0
    """Grasps whose gripper box model comes closer than this to the observed table are dropped (m)."""
    check_table: bool = True
    """Drop grasps that go below the observed table plane (world z = 0)."""
    mesh_faces: int = 4000
    """The completed mesh (MISE, ~30k faces) is decimated to this many faces (open3d quadric
    decimation) before transfer, or to the first of 2, 1.5, 3 times as many whose result is clean
    when this one folds through itself (``fgcore.predict.core.decimate``): the simulator's convex
    decomposition of a new mesh each frame dominates the time otherwise. 0 keeps the full mesh."""
    scene_grasps: int = 300
    """Grippers drawn in scene.mcap (evenly spread over the ranking; the best 10 also one by one)."""
    figure_grasps: int = 10
    """Best grasps drawn in best.png."""
    max_cloud_points: int = 60000
    """Scene points (the whole depth image) written to scene.mcap, evenly subsampled."""
    filter_decomposition_effort: str = ""
    """The simulator filter's convex decomposition of each frame's completed mesh: "" = the
    transfer section's ``filter_decomposition_effort`` (what Table I was measured with), or one of
    ``fgcore.sim.config.DECOMPOSITION_EFFORTS`` for predict alone (``vhacd``: bounded time on a new
    object, docs/predict.md)."""

    def validate(self) -> None:
        check(self.min_points >= 1, "min_points", "must be >= 1")
        check(self.table_clearance >= 0, "table_clearance", "must be >= 0")
        check(self.mesh_faces == 0 or self.mesh_faces >= 100, "mesh_faces", "must be 0 (no decimation) or >= 100")
        check(self.scene_grasps >= 1, "scene_grasps", "must be >= 1")
        check(self.figure_grasps >= 1, "figure_grasps", "must be >= 1")
        check(self.max_cloud_points >= 1, "max_cloud_points", "must be >= 1")
        check(self.filter_decomposition_effort in ("",) + DECOMPOSITION_EFFORTS, "filter_decomposition_effort",
              f"must be empty (the transfer section's) or one of {', '.join(DECOMPOSITION_EFFORTS)}")


@dataclass(frozen=True)
class Settings:
    """Everything ``predict`` reads from a params file: base, predict, transfer, sim, infer_geometry."""

    base: Any
    predict: PredictConfig
    transfer: Any
    sim: Any
    geometry: Any


def settings_for(params: str | Path | None = "params.yaml", seed: int | None = None) -> Settings:
    """``load_settings`` as the command and the API use it: the default name ``params.yaml``
    when no such file exists (outside a checkout) means all defaults, any other missing name is
    an error; ``seed`` overrides ``base.seed``."""
    if params is not None and not Path(params).is_file():
        if str(params) != "params.yaml":
            raise FuncGraspError(f"{params}: params file not found")
        params = None
    settings = load_settings(params)
    if seed is not None:
        settings = dataclasses.replace(settings, base=dataclasses.replace(settings.base, seed=int(seed)))
    return settings


def load_settings(params: str | Path | None) -> Settings:
    """Typed settings from a params.yaml (sections ``base``, ``predict``, ``transfer``, ``sim``,
    ``infer_geometry``, and ``gripper``, made the active one; every missing section takes its
    defaults). ``None``: all defaults."""
    data = load_params(params) if params is not None else {}
    return make_settings(load_base(data), data.get("predict"), data.get("transfer"), data.get("sim"), data.get("infer_geometry"),
                         data.get("gripper"))


def make_settings(base, predict=None, transfer=None, sim=None, infer_geometry=None, hand=None) -> Settings:
    """``Settings`` from a loaded ``base`` and the raw params sections (mappings or None for the
    defaults); ``hand`` (the ``gripper`` section) is made the active gripper."""
    gripper.activate(hand)  # the hand of the predicted grasps (and the filter's)
    predict_cfg = from_dict(PredictConfig, predict, "predict")
    transfer_cfg = from_dict(transfer_pipeline.TransferConfig, transfer, "transfer")
    if predict_cfg.filter_decomposition_effort:
        transfer_cfg = dataclasses.replace(transfer_cfg, filter_decomposition_effort=predict_cfg.filter_decomposition_effort)
    return Settings(base=base, predict=predict_cfg, transfer=transfer_cfg, sim=from_dict(SimConfig, sim, "sim"),
                    geometry=from_dict(InferGeometryConfig, infer_geometry, "infer_geometry"))


