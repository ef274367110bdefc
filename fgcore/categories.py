"""The category registry: a category is data, not code.

params.yaml's ``categories`` section maps a name to a ``Category``: its up axis, symmetry, real
size, where its meshes come from (a procedural generator of ``fgcore.dataset.procedural``, a
ShapeNetCore synset, an ACRONYM file prefix, or a folder of mesh files), the TransGrasp
augmentation family, and its source object for the ACRONYM labelling profile. ``base.categories``
picks the ones a run uses. ``fgcore.config.load_registry`` reads the section (this module imports
only ``fgcore.errors``, so ``fgcore.config`` can import it). Adding a category is a params.yaml
entry (README, "Add a category"); ``tests/test_e2e.py`` runs the tiny DAG on a category the code
has never heard of.

The built-in entries (``BUILTIN``) are the paper's mug, bowl and bottle and equal params.yaml
(``tests/test_config.py``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from fgcore.errors import ConfigError

AXES = ("x", "y", "z", "-x", "-y", "-z")
UP_AXES = AXES + ("auto",)
"""``up_axis`` values: a signed axis, or ``auto`` (found from each mesh's shape, ``detect_up_axis``)."""
FRONTS = ("none", "handle")
MEASURES = ("height", "diameter")
VARIANT_FAMILIES = ("taper_stretch", "stretch", "none")
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb")
OVERRIDABLE = ("train_pose", "train_completion", "fit_primitives", "train_segmentation")
"""The params.yaml sections a category may override (``Category.overrides``): the training stages',
each read only by its own per-category stage (and ``infer_geometry``, per category, for
``train_completion``), so an override can never make two stages disagree."""


def _check(ok: bool, key: str, why: str) -> None:
    if not ok:
        raise ConfigError(f"{key}: {why}")


@dataclasses.dataclass(frozen=True)
class Category:
    """One entry of params.yaml ``categories`` (everything the pipeline knows about a category)."""

    generator: str = ""
    """Procedural generator (``fgcore.dataset.procedural.GENERATORS``: mug, bowl, bottle) used by
    ``augment.source: procedural``; "" = none (the category needs ``mesh_folder`` then)."""
    mesh_folder: str = ""
    """A folder of mesh files (``*.obj|ply|stl|off|glb``, one object each, sorted by name), relative
    to the repository root or absolute. When set, the category's base shapes come from it
    whatever ``augment.source`` says, scaled into ``size`` and turned ``up_axis`` up."""
    up_axis: str = "z"
    """The axis that points up in the category's ACRONYM and ``mesh_folder`` meshes (ShapeNetCore
    v2 is always y up); ``augment.up_axes`` overrides it per object. ``auto``: found from each
    mesh's shape (``fgcore.dataset.canonical.detect_up_axis``, by ``open_top``), for sources
    whose up axes vary per object (acronym_more)."""
    open_top: bool = False
    """The object opens upwards (a cup, a bowl): ``up_axis: auto`` takes the side where central
    rays go deepest into it; otherwise (a bottle) its symmetry axis, narrow end up."""
    front: str = "none"
    """``handle``: detect the handle and turn it to +x (mugs); ``none``: keep the mesh's yaw."""
    symmetric: bool = False
    """Rotationally symmetric about up: the pose loss and metrics ignore the yaw."""
    size: tuple[float, ...] = (0.05, 0.3)
    """Real size range [min, max] (m) of ``size_measure``: procedural shapes are sampled in it,
    ShapeNet and ``mesh_folder`` meshes scaled into it."""
    size_measure: str = "height"
    """``height`` (bbox z extent) or ``diameter`` (largest horizontal extent)."""
    width: tuple[float, ...] = ()
    """Body width range [min, max] (m) for a procedural generator that takes one (mug: body
    diameter without the handle; bottle: body diameter, at most 0.45 of its height); empty = the
    generator's own range (mug 6.4-9.2 cm, bottle 4.5-7.8 cm). Not used for meshes from files."""
    variants: str = "none"
    """TransGrasp augmentation: ``taper_stretch`` (x9: 4 tapers, 4 stretches), ``stretch`` (x5:
    4 stretches) or ``none``."""
    shapenet_synset: str = ""
    """ShapeNetCore v2 synset id (``augment.source: shapenet``)."""
    acronym_prefix: str = ""
    """File-name prefix of the category's ACRONYM grasp files (``Mug_<id>_<scale>.h5``)."""
    acronym_source: str = ""
    """The ACRONYM h5 of the source object (``annotate_source.mode: acronym``), relative to the root."""
    overrides: dict = dataclasses.field(default_factory=dict)
    """This category's own values of training settings, ``{section: {key: value}}``, merged over that
    params.yaml section when its stage runs for the category (``fgcore.config.load_stage(...,
    category=)``), e.g. ``{train_segmentation: {iterations: 1200}}``; sections: ``OVERRIDABLE``;
    ``{}`` = the sections as they are. Keys and values are checked like the section's own."""

    def validate(self) -> None:
        _check(self.up_axis in UP_AXES, "up_axis", f"must be one of {', '.join(UP_AXES)}, got {self.up_axis!r}")
        _check(self.front in FRONTS, "front", f"must be one of {', '.join(FRONTS)}, got {self.front!r}")
        _check(self.size_measure in MEASURES, "size_measure", f"must be one of {', '.join(MEASURES)}, got {self.size_measure!r}")
        _check(self.variants in VARIANT_FAMILIES, "variants", f"must be one of {', '.join(VARIANT_FAMILIES)}, got {self.variants!r}")
        _check(len(self.size) == 2 and 0 < self.size[0] <= self.size[1] <= 2.0, "size",
               f"must be [min, max] in metres with 0 < min <= max <= 2, got {list(self.size)}")
        _check(len(self.width) in (0, 2) and (not self.width or 0 < self.width[0] <= self.width[1] <= 2.0), "width",
               f"must be [] or [min, max] in metres with 0 < min <= max <= 2, got {list(self.width)}")
        for section, values in self.overrides.items():
            _check(section in OVERRIDABLE, "overrides", f"{section!r} cannot be overridden per category (sections: {', '.join(OVERRIDABLE)})")
            _check(isinstance(values, dict), f"overrides.{section}", f"expected a mapping of keys, got {type(values).__name__}")
        _check(bool(self.generator or self.mesh_folder or self.shapenet_synset or self.acronym_prefix), "generator",
               "the category needs a mesh source: generator, mesh_folder, shapenet_synset or acronym_prefix")


BUILTIN: dict[str, Category] = {
    "mug": Category(generator="mug", up_axis="z", open_top=True, front="handle", symmetric=False, size=(0.08, 0.13),
                    size_measure="height", variants="taper_stretch", shapenet_synset="03797390", acronym_prefix="Mug",
                    acronym_source="../shared/data/acronym/grasps/Mug_62634df2ad8f19b87d1b7935311a2ed0_0.02328042176991366.h5",
                    overrides={"train_segmentation": {"iterations": 1200}}),
    "bowl": Category(generator="bowl", up_axis="z", open_top=True, front="none", symmetric=True, size=(0.10, 0.25),
                     size_measure="diameter", variants="taper_stretch", shapenet_synset="02880940", acronym_prefix="Bowl",
                     acronym_source="../shared/data/acronym/grasps/Bowl_8bb057d18e2fcc4779368d1198f406e7_0.00039522838962311325.h5"),
    "bottle": Category(generator="bottle", up_axis="y", front="none", symmetric=True, size=(0.15, 0.35),
                       size_measure="height", variants="stretch", shapenet_synset="02876657", acronym_prefix="Bottle",
                       acronym_source="../shared/data/acronym/grasps/Bottle_3108a736282eec1bc58e834f0b160845_0.01685461529193486.h5"),
}
"""The paper's categories (TransGrasp's source objects); params.yaml spells the same entries."""


def by_acronym_prefix(registry: Mapping[str, Category]) -> dict[str, str]:
    """ACRONYM file-name prefix -> category name."""
    return {c.acronym_prefix: name for name, c in registry.items() if c.acronym_prefix}
