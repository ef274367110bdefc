"""Typed config of the ``augment`` stage (params.yaml section ``augment``)."""

from __future__ import annotations

import dataclasses

from fgcore.config import check

SOURCES = ("procedural", "shapenet", "acronym", "procedural+shapenet", "procedural+acronym")


@dataclasses.dataclass(frozen=True)
class FillConfig:
    """Filled containers (``fgcore.dataset.fill``): some training objects of the open-top
    categories get contents, as real cups and bowls often have; test objects stay empty."""

    share: float = 0.0
    """Share of the training variants of each open-top category (``open_top`` in the registry)
    whose cavity is filled (a seeded draw per object); 0 = none."""
    level: tuple[float, float] = (0.3, 0.9)
    """Fill level, uniform in this range of the cavity's depth (floor to rim)."""
    heap_share: float = 0.5
    """Share of the filled objects that also get a heap of balls on the fill (fruit)."""
    heap_balls: tuple[int, int] = (2, 6)
    """Number of balls of a heap, uniform in this range (inclusive)."""
    heap_radius: tuple[float, float] = (0.08, 0.2)
    """Ball radius, uniform in this range of the object's larger horizontal extent."""

    def validate(self) -> None:
        check(0.0 <= self.share <= 1.0, "share", f"must be in [0, 1], got {self.share!r}")
        check(0.0 < self.level[0] <= self.level[1] <= 1.0, "level", f"must be 0 < lo <= hi <= 1, got {list(self.level)}")
        check(0.0 <= self.heap_share <= 1.0, "heap_share", f"must be in [0, 1], got {self.heap_share!r}")
        check(1 <= self.heap_balls[0] <= self.heap_balls[1], "heap_balls", f"must be 1 <= lo <= hi, got {list(self.heap_balls)}")
        check(0.0 < self.heap_radius[0] <= self.heap_radius[1] <= 0.5, "heap_radius",
              f"must be 0 < lo <= hi <= 0.5, got {list(self.heap_radius)}")


@dataclasses.dataclass(frozen=True)
class AugmentConfig:
    """Where base shapes come from, how many, augmentation and split."""

    source: str = "procedural"
    """Base shapes: "procedural" (generated), "shapenet" (ShapeNetCore v2 folder), "acronym", or
    a mix "procedural+shapenet" / "procedural+acronym" (``real_share`` of each category's
    ``n_base`` real, the rest generated; the split is drawn per source)."""
    root: str = ""
    """Folder of the real data for "shapenet" / "acronym" (ignored for "procedural")."""
    real_share: float = 0.5
    """Mixed sources only: the share of each category's ``n_base`` taken from the real source
    (rounded), the rest procedural; so a mix has as many base shapes as either source alone."""
    n_base: dict = dataclasses.field(default_factory=lambda: {"mug": 12, "bowl": 10, "bottle": 15})
    """Base shapes per category: generated for "procedural", the first n (sorted) for real data
    and ``mesh_folder`` categories (a category not named here: all of its meshes; a procedural
    one must be named)."""
    test_fraction: float = 0.2
    """Fraction of base shapes per category held out for test (with all their variants)."""
    augment: bool = True
    """Add the TransGrasp taper/stretch variants (x9 mugs and bowls, x5 bottles)."""
    up_axes: dict = dataclasses.field(default_factory=dict)
    """Up-axis overrides for real data, by category or "<Cat>_<id>" object key, e.g. {bottle: y}.
    Defaults: ShapeNet y; ACRONYM and ``mesh_folder`` meshes the registry's ``up_axis``."""
    remesh_resolution: int = 128
    """Real meshes that are open or made of several intersecting parts (typical of ShapeNet) are
    re-meshed watertight by voxel filling at this many voxels along their longest side;
    0 rejects them instead ("not_watertight") or keeps only their largest part."""
    fill: FillConfig = dataclasses.field(default_factory=FillConfig)
    """Filled training containers (``FillConfig``)."""
    segments: int = 48
    """Facets around the axis of revolved procedural bodies (the bowl and bottle generators use
    4/3 as many)."""
    contact_sheet_columns: int = 10
    """Objects per category in contact_sheet.png (the first base shapes, original variant)."""

    def validate(self) -> None:
        check(self.source in SOURCES, "source", f"must be one of {', '.join(SOURCES)}, got {self.source!r}")
        check(self.source == "procedural" or bool(self.root), "root", f"must name the data folder for source {self.source!r}")
        check(0.0 < self.real_share < 1.0, "real_share", f"must be in (0, 1), got {self.real_share!r}")
        check(0.0 <= self.test_fraction < 1.0, "test_fraction", "must be in [0, 1)")
        check(self.segments >= 12, "segments", "must be >= 12")
        check(self.remesh_resolution == 0 or 16 <= self.remesh_resolution <= 512, "remesh_resolution", "must be 0 or in [16, 512]")
        check(self.contact_sheet_columns >= 1, "contact_sheet_columns", "must be >= 1")
        for k, v in self.n_base.items():
            check(isinstance(v, int) and not isinstance(v, bool) and v >= 1, f"n_base.{k}", f"must be an integer >= 1, got {v!r}")
        for k, v in self.up_axes.items():
            check(isinstance(v, str), f"up_axes.{k}", "must be an axis name like y or -z")


def source_parts(cfg: AugmentConfig) -> tuple[str, ...]:
    """The sources of ``augment.source``: ("procedural",), ("shapenet",), ("procedural", "shapenet"), ..."""
    return tuple(cfg.source.split("+"))


def n_base_of(cfg: AugmentConfig, category: str, procedural: bool) -> int | None:
    """``augment.n_base`` of ``category`` from one source; None (all meshes) for a real source
    not named there. In a mixed source the real part is ``round(real_share * n)`` and the
    procedural part the rest.

    A procedural category must be named (it has no "all"), and so must any category of a mix."""
    mixed = len(source_parts(cfg)) > 1
    if category in cfg.n_base:
        n = int(cfg.n_base[category])
        if not mixed:
            return n
        real = int(round(cfg.real_share * n))
        return n - real if procedural else real
    check(not (procedural or mixed), f"augment.n_base.{category}", "missing: how many shapes to generate")
    return None
