"""Typed config of the ``augment`` stage (params.yaml section ``augment``)."""

from __future__ import annotations

import dataclasses

from fgcore.config import CATEGORIES, check

SOURCES = ("procedural", "shapenet", "acronym")


@dataclasses.dataclass(frozen=True)
class PerCategory:
    """An integer per category."""

    mug: int = 12
    """Mugs."""
    bowl: int = 10
    """Bowls."""
    bottle: int = 10
    """Bottles."""

    def validate(self) -> None:
        for c in CATEGORIES:
            check(getattr(self, c) >= 1, c, "must be >= 1")


@dataclasses.dataclass(frozen=True)
class SizeRanges:
    """Real-size ranges (metres) per category, [min, max]."""

    mug: tuple[float, ...] = (0.08, 0.13)
    """Mug height (bbox z extent)."""
    bowl: tuple[float, ...] = (0.10, 0.25)
    """Bowl diameter (largest horizontal bbox extent)."""
    bottle: tuple[float, ...] = (0.15, 0.35)
    """Bottle height (bbox z extent)."""

    def validate(self) -> None:
        for c in CATEGORIES:
            r = getattr(self, c)
            check(len(r) == 2 and 0 < r[0] <= r[1] <= 2.0, c, f"must be [min, max] in metres with 0 < min <= max, got {list(r)}")

    def measure(self, category: str) -> str:
        """Which extent the range constrains: "height" or "diameter"."""
        return "diameter" if category == "bowl" else "height"


@dataclasses.dataclass(frozen=True)
class AugmentConfig:
    """Where base shapes come from, how many, augmentation and split."""

    source: str = "procedural"
    """Base shapes: "procedural" (generated), "shapenet" (ShapeNetCore v2 folder) or "acronym"."""
    root: str = ""
    """Folder of the real data for "shapenet" / "acronym" (ignored for "procedural")."""
    n_base: PerCategory = PerCategory()
    """Base shapes per category: generated for "procedural", the first n (sorted) for real data."""
    test_fraction: float = 0.2
    """Fraction of base shapes per category held out for test (with all their variants)."""
    augment: bool = True
    """Add the TransGrasp taper/stretch variants (x9 mugs and bowls, x5 bottles)."""
    size_ranges: SizeRanges = SizeRanges()
    """Real sizes: procedural shapes are sampled in them, ShapeNet meshes scaled into them."""
    up_axes: dict = dataclasses.field(default_factory=dict)
    """Up-axis overrides for real data, by category or "<Cat>_<id>" object key, e.g. {bottle: y}.
    Defaults: ShapeNet y; ACRONYM mug z, bowl z, bottle y."""
    remesh_resolution: int = 128
    """Real meshes that are open or made of several intersecting parts (typical of ShapeNet) are
    re-meshed watertight by voxel filling at this many voxels along their longest side;
    0 rejects them instead ("not_watertight") or keeps only their largest part."""
    segments: int = 48
    """Facets around the axis of revolved procedural bodies (bowls and bottles use 4/3 as many)."""
    contact_sheet_columns: int = 10
    """Objects per category in contact_sheet.png (the first base shapes, original variant)."""

    def validate(self) -> None:
        check(self.source in SOURCES, "source", f"must be one of {', '.join(SOURCES)}, got {self.source!r}")
        check(self.source == "procedural" or bool(self.root), "root", f"must name the data folder for source {self.source!r}")
        check(0.0 <= self.test_fraction < 1.0, "test_fraction", "must be in [0, 1)")
        check(self.segments >= 12, "segments", "must be >= 12")
        check(self.remesh_resolution == 0 or 16 <= self.remesh_resolution <= 512, "remesh_resolution", "must be 0 or in [16, 512]")
        check(self.contact_sheet_columns >= 1, "contact_sheet_columns", "must be >= 1")
        for k, v in self.up_axes.items():
            check(isinstance(v, str), f"up_axes.{k}", "must be an axis name like y or -z")
