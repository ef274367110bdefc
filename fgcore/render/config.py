"""Typed config of the ``render`` stage (params.yaml section ``render``)."""

from __future__ import annotations

import dataclasses

from fgcore.config import check


def _range(r: tuple[float, ...], key: str, lo: float, hi: float) -> None:
    check(len(r) == 2 and lo <= r[0] <= r[1] <= hi, key, f"must be [min, max] with {lo} <= min <= max <= {hi}, got {list(r)}")


@dataclasses.dataclass(frozen=True)
class NoiseConfig:
    """Depth sensor noise (ToF/structured-light style); all draws come from the view's seeded RNG."""

    enabled: bool = True
    """Apply the noise model; false gives the exact ray-cast depth."""
    axial_a: float = 0.0012
    """Axial noise sigma at 0.4 m (m): sigma_z = a + b (z - 0.4)^2 + angle term (Nguyen et al. 2012)."""
    axial_b: float = 0.0019
    """Growth of the axial sigma with range (m^-1)."""
    angle_coeff: float = 0.0001
    """Incidence term: + angle_coeff / sqrt(z) * theta^2 / (pi/2 - theta)^2 (m)."""
    max_incidence_deg: float = 80.0
    """Pixels seen at a grazing angle beyond this return nothing."""
    edge_threshold: float = 0.02
    """A depth jump larger than this (m) between 4-neighbours is a discontinuity."""
    edge_width: int = 1
    """Pixels on each side of a discontinuity that are mixed pixels."""
    edge_dropout: float = 0.6
    """Probability that a mixed pixel returns nothing."""
    flying_pixels: float = 0.1
    """Probability that a surviving mixed pixel takes a depth between the two sides ('flying')."""
    flying_max_jump: float = 0.1
    """A would-be flying pixel across a larger jump (m) returns nothing instead, as the Azure
    Kinect's depth engine invalidates strongly mixed pixels (no metre-long streaks)."""
    pixel_dropout: float = 0.003
    """Probability that any pixel returns nothing."""
    quantize_mm: bool = True
    """Round depth to whole millimetres, as the Azure Kinect reports it."""

    def validate(self) -> None:
        check(self.axial_a >= 0 and self.axial_b >= 0 and self.angle_coeff >= 0, "axial_a", "noise coefficients must be >= 0")
        check(0 < self.max_incidence_deg <= 90, "max_incidence_deg", "must be in (0, 90]")
        check(self.edge_threshold > 0, "edge_threshold", "must be > 0")
        check(self.flying_max_jump >= 0, "flying_max_jump", "must be >= 0")
        check(0 <= self.edge_width <= 5, "edge_width", "must be in [0, 5]")
        for key in ("edge_dropout", "flying_pixels", "pixel_dropout"):
            check(0.0 <= getattr(self, key) <= 1.0, key, "must be a probability in [0, 1]")


@dataclasses.dataclass(frozen=True)
class RenderConfig:
    """Table-top single views of every accepted object (docs/render.md)."""

    views_per_object: int = 3
    """Views rendered per training object."""
    test_views_per_object: int = 4
    """Views rendered per test object."""
    width: int = 640
    """Image width (px). 640x480 is the central 480 rows of the Azure Kinect DK NFOV unbinned
    depth mode (640x576, fx ~ 504 px); set height 576 for the full frame."""
    height: int = 480
    """Image height (px)."""
    fx_range: tuple[float, ...] = (500.0, 510.0)
    """Focal length range (px), fy = fx: an Azure Kinect DK NFOV depth camera (fx ~ 504)."""
    principal_jitter: float = 3.0
    """Principal point offset from the image centre, uniform in +-this (px)."""
    distance_range: tuple[float, ...] = (0.5, 0.95)
    """Camera distance to the look-at point (m)."""
    elevation_deg_range: tuple[float, ...] = (20.0, 65.0)
    """Camera elevation above the table plane, seen from the object (degrees)."""
    height_range: tuple[float, ...] = (0.15, 1.0)
    """Allowed camera heights above the table (m); poses outside are redrawn."""
    target_jitter: float = 0.02
    """Look-at point jitter around the object centre (m, per axis)."""
    roll_deg: float = 5.0
    """Camera roll about its optical axis, uniform in +-this (degrees)."""
    object_offset: float = 0.05
    """Object position on the table, uniform in +-this around the origin (m, x and y)."""
    table_half_extents: tuple[float, ...] = (0.6, 0.4)
    """Table half sizes along world x and y (m); the table top is the plane z = 0."""
    table_offset: float = 0.2
    """Table centre offset from the origin, uniform in +-this (m, x and y)."""
    floor_depth: float = 0.75
    """The floor is the plane z = -floor_depth (m); seen past the table edges."""
    min_range: float = 0.25
    """Sensor minimum range (m): nearer surfaces return nothing."""
    max_range: float = 3.86
    """Sensor maximum range (m): the Azure Kinect NFOV unbinned operating limit."""
    min_mask_pixels: int = 400
    """A view must show at least this many object pixels ..."""
    border_margin: int = 4
    """... and keep the object this many pixels away from the image border; else it is redrawn."""
    max_tries: int = 50
    """Pose draws per view before the stage fails for that object."""
    noise: NoiseConfig = NoiseConfig()
    """Depth noise model."""
    depth_encoding: str = "16UC1"
    """Depth encoding in views.mcap: "16UC1" (uint16 mm: lossless for the mm-quantised depth of
    ``noise.quantize_mm``, and a fraction of the size) or "32FC1" (float32 m, exact for any depth)."""
    depth_margin_px: int = 16
    """views.mcap keeps the depth of the object's mask grown by this many pixels (a square
    neighbourhood) and stores 0 (no return) elsewhere; -1 keeps the whole frame. Every stage reads
    depth only under the mask (partial clouds, TSDFs), and the table's sensor noise is most of the
    recording's bytes: 16 px gives 14.0 MB for the default 870 views, the whole frame 205 MB."""
    max_objects: int = 0
    """Render only the first n accepted objects per category (0 = all); for quick runs."""
    contact_sheet_views: int = 12
    """Views shown in contact_sheet.png (spread over categories)."""

    def validate(self) -> None:
        check(self.views_per_object >= 1, "views_per_object", "must be >= 1")
        check(self.test_views_per_object >= 1, "test_views_per_object", "must be >= 1")
        check(16 <= self.width <= 4096, "width", "must be in [16, 4096]")
        check(16 <= self.height <= 4096, "height", "must be in [16, 4096]")
        _range(self.fx_range, "fx_range", 1.0, 1e5)
        check(self.principal_jitter >= 0, "principal_jitter", "must be >= 0")
        _range(self.distance_range, "distance_range", 0.05, 10.0)
        _range(self.elevation_deg_range, "elevation_deg_range", 0.0, 89.0)
        _range(self.height_range, "height_range", 0.0, 10.0)
        check(self.target_jitter >= 0 and self.object_offset >= 0 and self.table_offset >= 0, "target_jitter", "offsets must be >= 0")
        check(0 <= self.roll_deg <= 45, "roll_deg", "must be in [0, 45]")
        check(len(self.table_half_extents) == 2 and min(self.table_half_extents) > 0, "table_half_extents", "must be two positive sizes")
        check(self.floor_depth > 0, "floor_depth", "must be > 0")
        check(0 <= self.min_range < self.max_range, "min_range", "must be >= 0 and below max_range")
        check(self.min_mask_pixels >= 1, "min_mask_pixels", "must be >= 1")
        check(self.border_margin >= 0, "border_margin", "must be >= 0")
        check(self.max_tries >= 1, "max_tries", "must be >= 1")
        check(self.depth_encoding in ("32FC1", "16UC1"), "depth_encoding", f"must be 32FC1 or 16UC1, got {self.depth_encoding!r}")
        check(self.depth_encoding == "32FC1" or (self.noise.enabled and self.noise.quantize_mm), "depth_encoding",
              "16UC1 stores whole millimetres: it needs noise.enabled and noise.quantize_mm (else use 32FC1)")
        check(self.depth_margin_px >= -1, "depth_margin_px", "must be >= 0, or -1 for the whole frame")
        check(self.max_objects >= 0, "max_objects", "must be >= 0")
        check(self.contact_sheet_views >= 1, "contact_sheet_views", "must be >= 1")
