"""Single camera views and the MCAP camera-recording format they are stored in.

A :class:`View` is one depth frame of a calibrated pinhole camera (OpenCV frame: x right, y down,
z forward), with an optional instance mask and the poses ``T_world_cam`` and ``T_world_obj``.

Recording format (written by :func:`write_views`, read by :func:`read_views`; docs/render.md)::

    /camera/calibration  foxglove.CameraCalibration  K, width, height, frame_id "camera"
    /camera/mask         foxglove.RawImage mono8     255 = object pixels (optional for readers)
    /camera/depth        foxglove.RawImage 32FC1     metres, 0 = no return (16UC1 mm accepted); the render
                                                     keeps it only near the mask (``depth_region``)
    /tf                  foxglove.FrameTransforms    world->camera, and world->object for our renders
    metadata "funcgrasp.view" (one record per view): view_id, object_id, category, split,
             log_time_ns, and T_world_cam / T_world_obj as 16 exact floats (row-major JSON)

View k is logged at ``log_time_ns`` (default k * 100 ms) and every message's header timestamp is
that time, so the same views give byte-identical files. The reader matches depth, mask and
calibration by header timestamp (the log time where a header stamp is zero), resolves the camera
and object poses from any transforms on /tf and /tf_static (a chain through a tf tree is fine;
the exact metadata copy of a pose is used when it agrees with /tf, so poses round-trip
bit-exactly through the quaternions), and decodes protobuf (Foxglove SDK) or JSON-encoded
Foxglove messages, so a user's own recording of an RGB-D camera can be read with the same
function.

Modules by concern: ``view`` (the View, constants, quaternion -> pose, depth encoding),
``write`` (``write_views``), ``decode`` (message fields and images), ``tf_buffer`` (the
transform buffer), ``read`` (``read_views``), ``index`` (the ``views/v1`` table). Their public
names are re-exported here.
"""

from __future__ import annotations

from fgcore.schemas import VIEWS_SCHEMA
from fgcore.transforms import matrix_to_quat
from fgcore.views.decode import decode_image
from fgcore.views.index import index_row, read_view_index, views_table
from fgcore.views.read import read_views
from fgcore.views.view import (
    DEPTH_ENCODINGS,
    FORMAT_VERSION,
    RECORDING_METADATA,
    VIEW_METADATA,
    VIEW_PERIOD_NS,
    View,
    encode_depth,
    pose_from_tq,
    quat_to_matrix,
)
from fgcore.views.write import depth_near_mask, write_views

__all__ = [
    "DEPTH_ENCODINGS",
    "FORMAT_VERSION",
    "RECORDING_METADATA",
    "VIEW_METADATA",
    "VIEWS_SCHEMA",
    "VIEW_PERIOD_NS",
    "View",
    "decode_image",
    "depth_near_mask",
    "encode_depth",
    "index_row",
    "matrix_to_quat",
    "pose_from_tq",
    "quat_to_matrix",
    "read_view_index",
    "read_views",
    "views_table",
    "write_views",
]
