"""Typed params.yaml sections of the geometry stages (train_pose, train_completion, infer_geometry)."""

from __future__ import annotations

from dataclasses import dataclass

from fgcore.config import check


@dataclass(frozen=True)
class SynthViewsConfig:
    """Extra training views rendered here from the training meshes (added to the render stage's)."""

    views_per_object: int = 3
    """Extra views per training object (0: only the render stage's views)."""
    distance_range: tuple[float, ...] = (0.5, 0.95)
    """Camera distance to the object (m), as the render stage's default."""
    elevation_deg_range: tuple[float, ...] = (20.0, 65.0)
    """Camera elevation above the table (degrees)."""
    depth_noise: float = 0.0015
    """Gaussian depth noise sigma (m)."""
    test_views_per_object: int = 4
    """Views per test object rendered here when the render stage has none for the category."""

    def validate(self) -> None:
        check(self.views_per_object >= 0, "views_per_object", "must be >= 0")
        check(self.test_views_per_object >= 1, "test_views_per_object", "must be >= 1")
        check(len(self.distance_range) == 2 and 0 < self.distance_range[0] <= self.distance_range[1], "distance_range", "must be [lo, hi] > 0")
        check(len(self.elevation_deg_range) == 2 and 0 < self.elevation_deg_range[0] <= self.elevation_deg_range[1] < 90,
              "elevation_deg_range", "must be [lo, hi] in (0, 90)")
        check(self.depth_noise >= 0, "depth_noise", "must be >= 0")


@dataclass(frozen=True)
class TrainPoseConfig:
    """Category-level pose estimator training (``fgcore.geometry.pose``)."""

    iterations: int = 3000
    """Adam iterations."""
    batch_size: int = 32
    """Views per batch."""
    n_points: int = 256
    """Points sampled from each partial cloud."""
    width: int = 64
    """PointNet width (per-point features 2 * width)."""
    lr: float = 0.001
    """Initial learning rate (cosine decay)."""
    aug_deg: float = 15.0
    """Max rotation about the camera centre applied to cloud and pose (degrees)."""
    jitter: float = 0.001
    """Gaussian point jitter (m)."""
    min_points: int = 50
    """Views with fewer valid points are skipped (and counted)."""
    synth: SynthViewsConfig = SynthViewsConfig()
    """Extra rendered training views."""

    def validate(self) -> None:
        check(self.iterations >= 1, "iterations", "must be >= 1")
        check(self.batch_size >= 1, "batch_size", "must be >= 1")
        check(self.n_points >= 16, "n_points", "must be >= 16")
        check(self.width >= 8, "width", "must be >= 8")
        check(self.lr > 0, "lr", "must be > 0")
        check(0 <= self.aug_deg <= 90, "aug_deg", "must be in [0, 90]")
        check(self.jitter >= 0, "jitter", "must be >= 0")
        check(self.min_points >= 1, "min_points", "must be >= 1")


@dataclass(frozen=True)
class TrainCompletionConfig:
    """Shape completion network training (``fgcore.geometry.completion``)."""

    resolution: int = 32
    """TSDF / occupancy grid resolution over the normalised cube (multiple of 8)."""
    trunc_voxels: float = 3.0
    """TSDF truncation (voxels)."""
    channels: int = 8
    """Base channels of the 3D U-Net."""
    iterations: int = 1500
    """Adam iterations."""
    batch_size: int = 6
    """Volumes per batch."""
    lr: float = 0.003
    """Initial learning rate (cosine decay)."""
    pos_weight: float = 3.0
    """BCE weight of occupied voxels (they are 3-15 % of the cube)."""
    occupancy_threshold: float = 0.25
    """A target voxel is occupied when this share of its 2^3 sub-samples is inside the mesh."""
    fine_resolution: int = 64
    """Resolution of the per-object occupancy grid the targets are resampled from."""
    out_resolution: int = 64
    """Resolution of the occupancy grid the implicit decoder is evaluated on (``complete``)."""
    decoder_hidden: int = 64
    """Width of the implicit occupancy decoder MLP."""
    query_points: int = 2048
    """Decoder query points per volume and iteration."""
    point_weight: float = 1.0
    """Weight of the decoder's point BCE against the voxel loss."""
    n_near: int = 6000
    """Near-surface decoder points per object (surface samples + noise)."""
    n_uniform: int = 2000
    """Uniform decoder points per object (also the points of the reported IoU)."""
    near_sigma: float = 0.01
    """Noise of half the near-surface points (normalised units; the other half 4x)."""
    perturb_rot_deg: float = 8.0
    """Pose perturbation of the third input variant: rotation (degrees, random axis)."""
    perturb_trans: float = 0.01
    """... translation (m, per axis Gaussian sigma)."""
    perturb_scale: float = 0.08
    """... relative scale (Gaussian sigma)."""
    max_views: int = 150
    """Training views used (evenly spaced over the train set; 0 = all): the data step costs ~0.3 s a view."""
    variants: tuple[str, ...] = ("truth", "estimated", "perturbed")
    """Poses each training view is canonicalised with."""
    synth: SynthViewsConfig = SynthViewsConfig()
    """Extra rendered training views (keep equal to train_pose.synth to reuse the same views)."""

    def validate(self) -> None:
        check(self.resolution >= 8 and self.resolution % 8 == 0, "resolution", "must be a multiple of 8")
        check(self.trunc_voxels > 0, "trunc_voxels", "must be > 0")
        check(self.channels >= 4, "channels", "must be >= 4")
        check(self.iterations >= 1, "iterations", "must be >= 1")
        check(self.batch_size >= 1, "batch_size", "must be >= 1")
        check(self.lr > 0, "lr", "must be > 0")
        check(self.pos_weight > 0, "pos_weight", "must be > 0")
        check(0 < self.occupancy_threshold <= 1, "occupancy_threshold", "must be in (0, 1]")
        check(self.max_views >= 0, "max_views", "must be >= 0")
        check(self.fine_resolution >= self.resolution, "fine_resolution", "must be >= resolution")
        check(self.out_resolution >= 8, "out_resolution", "must be >= 8")
        check(self.decoder_hidden >= 8, "decoder_hidden", "must be >= 8")
        check(self.query_points >= 16, "query_points", "must be >= 16")
        check(self.point_weight >= 0, "point_weight", "must be >= 0")
        check(self.n_near >= 0 and self.n_uniform >= 100, "n_uniform", "n_uniform must be >= 100 and n_near >= 0")
        check(self.near_sigma > 0, "near_sigma", "must be > 0")
        check(len(self.variants) >= 1 and set(self.variants) <= {"truth", "estimated", "perturbed"}, "variants",
              "must be a non-empty subset of [truth, estimated, perturbed]")


@dataclass(frozen=True)
class InferGeometryConfig:
    """Per-view geometric inference (``fgcore.geometry.infer``)."""

    mise_base_resolution: int = 16
    """MISE coarse grid cells per axis."""
    mise_steps: int = 2
    """MISE refinements (final resolution base * 2^steps)."""
    threshold: float = 0.5
    """Occupancy iso-level."""
    min_points: int = 50
    """Minimum valid points in a view's mask; fewer is a named failure."""
    n_eval_points: int = 10000
    """Surface samples per mesh for Chamfer / completeness / normal consistency."""
    n_iou_points: int = 50000
    """Uniform points for IoU."""
    oracle_pose: bool = True
    """Also complete with the true pose and report those metrics (diagnostic)."""
    max_views: int = 0
    """Cap on test views per category (0 = all)."""
    figure_views: int = 4
    """Views shown in the side-by-side PNG."""

    def validate(self) -> None:
        check(self.mise_base_resolution >= 4, "mise_base_resolution", "must be >= 4")
        check(0 <= self.mise_steps <= 4, "mise_steps", "must be in [0, 4]")
        check(0 < self.threshold < 1, "threshold", "must be in (0, 1)")
        check(self.min_points >= 1, "min_points", "must be >= 1")
        check(self.n_eval_points >= 100, "n_eval_points", "must be >= 100")
        check(self.n_iou_points >= 100, "n_iou_points", "must be >= 100")
        check(self.max_views >= 0, "max_views", "must be >= 0")
        check(self.figure_views >= 0, "figure_views", "must be >= 0")
