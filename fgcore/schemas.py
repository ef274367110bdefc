"""Every Parquet artifact schema, in one module importable without torch (the contracts layer).

Each schema carries ``funcgrasp.schema: <name>/v<k>`` (``fgcore.artifacts.schema``); the module
that writes a table re-exports its schema under the old name. Readers of an artifact import the
schema from here, so reading a table never loads the stage that wrote it (docs/DESIGN.md).
Frames and units are in each column's description below and in docs/ARTIFACTS.md.
"""

from __future__ import annotations

import pyarrow as pa

from fgcore.artifacts import POSE_TYPE, VEC3_TYPE, schema

# ---- written by fgcore/dataset/objects.py

OBJECTS_SCHEMA = schema(
    "objects/v1",
    [
        pa.field("object_id", pa.string(), nullable=False),
        pa.field("category", pa.string(), nullable=False),
        pa.field("source", pa.string(), nullable=False),
        pa.field("base_shape", pa.string(), nullable=False),
        pa.field("augmentation", pa.string(), nullable=False),
        pa.field("taper", pa.float64()),
        pa.field("stretch", pa.float64()),
        pa.field("split", pa.string()),
        pa.field("extents", VEC3_TYPE),
        pa.field("volume", pa.float64()),
        pa.field("watertight", pa.bool_()),
        pa.field("mesh_path", pa.string()),
        pa.field("rejection_reason", pa.string()),
        pa.field("keypoints_json", pa.string()),
        pa.field("repairs", pa.string()),
    ],
)
"""objects/v1: see docs/DESIGN.md; extents (3,) m in the canonical frame, volume m^3."""


# ---- written by fgcore/views/index.py

VIEWS_SCHEMA = schema(
    "views/v1",
    [
        pa.field("view_index", pa.int64(), nullable=False),
        pa.field("view_id", pa.string(), nullable=False),
        pa.field("object_id", pa.string()),
        pa.field("category", pa.string()),
        pa.field("split", pa.string()),
        pa.field("log_time_ns", pa.int64(), nullable=False),
        pa.field("T_world_cam", POSE_TYPE, nullable=False),
        pa.field("T_world_obj", POSE_TYPE),
        pa.field("n_mask_pixels", pa.int64(), nullable=False),
        pa.field("n_valid_mask_pixels", pa.int64(), nullable=False),
        pa.field("K", pa.list_(pa.field("element", pa.float64()), 9), nullable=False),
        pa.field("width", pa.int64(), nullable=False),
        pa.field("height", pa.int64(), nullable=False),
    ],
)
"""views/v1, one row per view of views.mcap in recording order: view_index (position in the
file), view_id, object_id, category, split, log_time_ns, T_world_cam, T_world_obj (row-major
4x4), n_mask_pixels (object pixels), n_valid_mask_pixels (object pixels with a depth return),
K (3x3 row-major), width, height."""


# ---- written by fgcore/geometry/infer.py

GEOMETRY_SCHEMA = schema("geometry/v1", [
    pa.field("view_id", pa.string(), nullable=False),
    pa.field("object_id", pa.string()),
    pa.field("category", pa.string()),
    pa.field("status", pa.string(), nullable=False),  # "ok" | "failed"
    pa.field("error", pa.string()),
    pa.field("T_cam_obj_est", POSE_TYPE),
    pa.field("T_cam_obj_true", POSE_TYPE),
    pa.field("scale_est", pa.float64()),
    pa.field("scale_true", pa.float64()),
    pa.field("mesh_path", pa.string()),
    pa.field("field_path", pa.string()),
    pa.field("n_vertices", pa.int64()),
    pa.field("confidence_mean", pa.float64()),
    pa.field("rot_err_deg", pa.float64()),
    pa.field("trans_err_cm", pa.float64()),
    pa.field("scale_err_pct", pa.float64()),
    pa.field("up_err_deg", pa.float64()),
    pa.field("iou", pa.float64()),
    pa.field("chamfer_l1", pa.float64()),
    pa.field("accuracy", pa.float64()),
    pa.field("completeness", pa.float64()),
    pa.field("normal_consistency", pa.float64()),
    pa.field("seconds", pa.float64()),
])
"""geometry/v1: one row per view; metric columns null when unknown (failure or no ground truth).
Chamfer-type distances are fractions of the true bbox diagonal (see ``fgcore.geometry.metrics``)."""


# ---- written by fgcore/grasps.py

GRASPS_SCHEMA = schema(
    "grasps/v1",
    [
        pa.field("grasp_id", pa.int64(), nullable=False),
        pa.field("object_id", pa.string()),
        pa.field("T_obj_gripper", POSE_TYPE, nullable=False),
        pa.field("T_cam_gripper", POSE_TYPE),
        pa.field("width", pa.float64(), nullable=False),
        pa.field("contact_left", VEC3_TYPE),
        pa.field("contact_right", VEC3_TYPE),
        pa.field("success", pa.bool_()),
        pa.field("failure_reason", pa.string()),
        pa.field("validity", pa.float64()),
        pa.field("confidence", pa.float64()),
        pa.field("rank", pa.int64()),
        pa.field("origin", pa.string()),
    ],
)
"""success: simulator or label verdict (null: not judged); failure_reason: the simulator's reason
(null on success); validity: NSGF q (logit > 0 is valid); confidence: shape-aware confidence used
for ranking; rank: 0 = best; origin: where the grasp came from ("acronym_flex", "antipodal_sim",
"nsgf", "transfer", "baseline_fixed", "baseline_antipodal", ...)."""


# ---- written by fgcore/primitives/pipeline.py

SHAPES_SCHEMA = schema(
    "primitive_shapes/v1",
    [
        pa.field("object_id", pa.string(), nullable=False),
        pa.field("split", pa.string(), nullable=False),
        pa.field("status", pa.string(), nullable=False),
        pa.field("reason", pa.string()),
        pa.field("scale", pa.float64()),
        pa.field("near_l1_m", pa.float64()),
        pa.field("sign_acc", pa.float64()),
        pa.field("iou", pa.float64()),
        pa.field("n_present", pa.int32()),
    ],
)
"""primitive_shapes/v1: one row per accepted object of the category. status: "ok" | "skipped"
(cannot be sampled) | "diverged" (fit error above ``max_error``) | "unused" (beyond
``max_train_shapes``); scale = bbox diagonal (m);
near_l1_m = mean |SDF error| near the surface (m); sign_acc / iou on uniform samples; n_present =
primitives that own at least one labelled surface point."""


PRIMITIVES_SCHEMA = schema(
    "primitives/v1",
    [
        pa.field("object_id", pa.string(), nullable=False),
        pa.field("split", pa.string(), nullable=False),
        pa.field("primitive", pa.int16(), nullable=False),
        pa.field("centre", VEC3_TYPE, nullable=False),
        pa.field("radius", pa.float64(), nullable=False),
        pa.field("centre_norm", VEC3_TYPE, nullable=False),
        pa.field("radius_norm", pa.float64(), nullable=False),
        pa.field("n_points", pa.int32(), nullable=False),
        pa.field("surface_centre", VEC3_TYPE, nullable=False),
    ],
)
"""primitives/v1: N_S rows per "ok" shape. centre (m, metric canonical) and radius (m) of sphere
j; the same in the normalised frame; n_points = labelled surface points owned by j;
surface_centre = Mean Shift centre of those points (NaN when n_points == 0), i.e. what
``primitive_centres`` estimates from the segmentation net."""


LABELS_SCHEMA = schema(
    "primitive_labels/v1",
    [
        pa.field("object_id", pa.string(), nullable=False),
        pa.field("split", pa.string(), nullable=False),
        pa.field("x", pa.float32(), nullable=False),
        pa.field("y", pa.float32(), nullable=False),
        pa.field("z", pa.float32(), nullable=False),
        pa.field("label", pa.int16(), nullable=False),
    ],
)
"""primitive_labels/v1: ``label_points`` rows per "ok" shape: an area-uniform surface point (m,
metric canonical) and the index of its closest sphere primitive."""


# ---- written by fgcore/transfer/run.py

TARGETS_SCHEMA = schema(
    "transfer_targets/v1",
    [
        pa.field("view_id", pa.string(), nullable=False),
        pa.field("object_id", pa.string(), nullable=False),
        pa.field("category", pa.string(), nullable=False),
        pa.field("status", pa.string(), nullable=False),
        pa.field("error", pa.string()),
        pa.field("T_cam_obj_est", POSE_TYPE),
        pa.field("scale_est", pa.float64()),
        pa.field("n_grasps", pa.int64()),
        pa.field("n_fixed_transfer", pa.int64()),
        pa.field("n_antipodal_cloud", pa.int64()),
        pa.field("stats_json", pa.string()),
    ],
)
"""One row per target view: status "ok" | "failed" (error says why), the estimated pose used,
grasp counts per method and the step statistics and timings as JSON."""


# ---- written by fgcore/evaluation/protocol.py

EVAL_SCHEMA = schema(
    "evaluation/v1",
    [
        pa.field("method", pa.string(), nullable=False),
        pa.field("mode", pa.string(), nullable=False),
        pa.field("category", pa.string(), nullable=False),
        pa.field("view_id", pa.string(), nullable=False),
        pa.field("object_id", pa.string(), nullable=False),
        pa.field("grasp_index", pa.int64(), nullable=False),
        pa.field("rank", pa.int64()),
        pa.field("success", pa.bool_(), nullable=False),
        pa.field("reason", pa.string(), nullable=False),
        pa.field("n_valid", pa.int64(), nullable=False),
    ],
)
"""One row per scored grasp. n_valid: the object's number of valid grasps for that method."""


# ---- written by fgcore/evaluation/real.py

REAL_SCORES = [
    ("precision", pa.float64()), ("coverage", pa.float64()), ("best_hit", pa.bool_()), ("top10_precision", pa.float64()),
    ("median_nearest_label_m", pa.float64()), ("n_pred", pa.int64()), ("n_success_labels", pa.int64()),
    ("sim_success", pa.float64()), ("sim_best", pa.bool_()), ("sim_scored", pa.int64()), ("sim_reasons", pa.string()),
]
REAL_SCHEMA = schema(
    "evaluate_real/v1",
    [
        pa.field("object", pa.string(), nullable=False),
        pa.field("category", pa.string(), nullable=False),
        pa.field("half", pa.string(), nullable=False),
        pa.field("view", pa.string(), nullable=False),
        pa.field("up_axis", pa.string()),
        pa.field("flex_success_rate", pa.float64()),
        pa.field("pose_error_deg", pa.float64()),
        pa.field("up_error_deg", pa.float64()),
        pa.field("symmetric", pa.bool_()),
        pa.field("pose_error_cm", pa.float64()),
        *[pa.field(name, t) for name, t in REAL_SCORES],
        *[pa.field(f"antipodal_{name}", t) for name, t in REAL_SCORES],
    ],
)
"""evaluate_real/v1: one row per view of a real ACRONYM object. ``half``: its half of
params/sim_split.yaml (tune / val, "" if in neither). Scores of FuncGrasp's grasps and, prefixed
``antipodal_``, the antipodal baseline's on the same view: label precision / coverage against the
object's successful FleX labels within the stage's radius (m, mean control-point distance), best
and top-10 hits, median distance of a prediction to its nearest label (m), prediction and label
counts; with ``simulate``: ``sim_success`` of the scored sample on the true mesh, ``sim_best``
(the rank-0 grasp), ``sim_scored``, ``sim_reasons`` (JSON {reason: count}); null where not run.
Pose errors in deg / cm (``up_error_deg``: the up axis alone, symmetric categories' only)."""
