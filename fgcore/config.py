"""Typed stage configs loaded from params.yaml.

Each stage owns one params.yaml section; it loads into a frozen dataclass that rejects unknown
keys and bad values with a one-line ``ConfigError`` naming the key (``augment.n_base``).

Write a config like this::

    @dataclass(frozen=True)
    class RenderConfig:
        views_per_object: int = 4
        '''Single views rendered per object.'''
        noise: bool = True
        '''Apply the depth noise model.'''

        def validate(self) -> None:
            check(self.views_per_object >= 1, "views_per_object", "must be >= 1")

and load it with ``base, cfg = load_stage("params.yaml", "render", RenderConfig)``.
Supported field types: bool, int, float, str, Optional[...] of those, tuple[T, ...] (from a
YAML list), dict (passed through), and nested dataclasses (from a YAML mapping).
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import importlib
import math
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from fgcore.categories import BUILTIN, Category
from fgcore.errors import ConfigError

T = TypeVar("T")

CATEGORIES = tuple(BUILTIN)
"""The built-in categories (``fgcore.categories.BUILTIN``); a run's are ``base.categories``."""

SECTIONS: dict[str, str] = {
    "base": "fgcore.config:BaseConfig",
    "categories": "fgcore.categories:Category",
    "augment": "fgcore.dataset.config:AugmentConfig",
    "render": "fgcore.render.config:RenderConfig",
    "annotate_source": "fgcore.labelling.source:AnnotateSourceConfig",
    "sim": "fgcore.sim.config:SimConfig",
    "gripper": "fgcore.gripper:GripperSpec",
    "train_pose": "fgcore.geometry.config:TrainPoseConfig",
    "train_completion": "fgcore.geometry.config:TrainCompletionConfig",
    "infer_geometry": "fgcore.geometry.config:InferGeometryConfig",
    "fit_source": "fgcore.nsgf.source:FitSourceConfig",
    "fit_primitives": "fgcore.primitives.config:FitPrimitivesConfig",
    "train_segmentation": "fgcore.primitives.config:TrainSegmentationConfig",
    "transfer": "fgcore.transfer.pipeline:TransferConfig",
    "evaluate": "fgcore.evaluation.run:EvaluateConfig",
    "evaluate_real": "fgcore.evaluation.real:EvaluateRealConfig",
    "predict": "fgcore.predict:PredictConfig",
}
"""Every params.yaml section and the config class that owns it (``module:Class``, imported lazily
by ``section_class``: some owners import torch; ``categories`` maps names to ``Category``).
A section not named here is an error in ``load_params``; ``tests/test_config.py`` checks that
each class's defaults equal params.yaml."""


def section_class(section: str) -> type:
    """The config class of a params.yaml ``section`` (see ``SECTIONS``)."""
    if section not in SECTIONS:
        raise ConfigError(f"{section}: unknown params section (known: {', '.join(SECTIONS)})")
    module, name = SECTIONS[section].split(":")
    return getattr(importlib.import_module(module), name)


def check(ok: bool, key: str, why: str) -> None:
    """Raise ``ConfigError('<key>: <why>')`` unless ``ok``; used inside ``validate``."""
    if not ok:
        raise ConfigError(f"{key}: {why}")


@dataclasses.dataclass(frozen=True)
class BaseConfig:
    """The ``base`` section shared by every stage."""

    seed: int = 0
    """Root seed; each stage derives its generators from it (see ``rng``)."""
    threads: int = 2
    """Worker processes / torch threads a stage may use."""
    categories: tuple[str, ...] = CATEGORIES
    """Categories the pipeline runs on (names from the ``categories`` registry)."""
    registry: Mapping[str, Category] = dataclasses.field(default_factory=lambda: dict(BUILTIN),
                                                         metadata={"section": "categories"})
    """The category registry: params.yaml's top-level ``categories`` section (``load_base``),
    not a key of ``base``."""

    def validate(self) -> None:
        check(self.threads >= 1, "threads", "must be >= 1")
        check(len(self.categories) >= 1, "categories", "must name at least one category")
        for c in self.categories:
            check(c in self.registry, "categories", f"unknown category {c!r} (params.yaml categories: {', '.join(self.registry)})")
        dup = sorted({c for c in self.categories if self.categories.count(c) > 1})
        check(not dup, "categories", f"{dup[0] if dup else ''!r} is listed twice")

    def category(self, name: str) -> Category:
        """The registry entry of ``name``; an unknown name is a one-line ``ConfigError``."""
        return require_category(name, self)


def _field_default(f: dataclasses.Field) -> Any:
    """The default value of a dataclass field (``None`` if it has none)."""
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _coerce(value: Any, tp: Any, key: str, default: Any = None) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(value, inner[0], key, default)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{key}: expected a mapping, got {type(value).__name__}")
        return from_dict(tp, value, key, base=default if isinstance(default, tp) else None)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected a list, got {type(value).__name__}")
        elem = args[0] if args else Any
        return tuple(_coerce(v, elem, f"{key}[{i}]") for i, v in enumerate(value))
    if tp is dict or origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a mapping, got {type(value).__name__}")
        return dict(value)
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise ConfigError(f"{key}: must be finite, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        return value
    return value


def from_dict(cls: type[T], data: Mapping[str, Any] | None, section: str, base: T | None = None) -> T:
    """Build the frozen dataclass ``cls`` from a mapping, naming ``section.key`` in errors.

    Unknown keys, non-string keys, a section that is not a mapping and ill-typed values raise
    ``ConfigError``; missing keys take the defaults: those of ``base`` if given, else the field
    defaults. A nested section given in part keeps its parent's default for the rest
    (``transfer.fit: {lr: 2e-4}`` keeps ``TransferConfig``'s ``fit.balance_validity``).
    ``cls.validate()`` (if defined) runs last and its ``ConfigError`` key is prefixed.
    """
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{section}: expected a mapping, got {type(data).__name__} {data!r:.40}")
    odd = [k for k in data if not isinstance(k, str)]
    if odd:
        raise ConfigError(f"{section}: keys must be strings, got {odd[0]!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if "section" not in f.metadata}  # not from this mapping
    unknown = sorted(set(data) - set(fields))
    if unknown:
        close = difflib.get_close_matches(unknown[0], fields, n=1)
        hint = f"did you mean {close[0]!r}?" if close else f"known: {', '.join(fields)}"
        raise ConfigError(f"{section}.{unknown[0]}: unknown key ({hint})")
    kwargs = {}
    for name, f in fields.items():
        if name in data:
            default = getattr(base, name) if base is not None else _field_default(f)
            kwargs[name] = _coerce(data[name], hints[name], f"{section}.{name}", default)
    try:
        obj = dataclasses.replace(base, **kwargs) if base is not None else cls(**kwargs)
    except TypeError as exc:  # a required field without default
        raise ConfigError(f"{section}: {exc}") from None
    validate = getattr(obj, "validate", None)
    if validate is not None:
        try:
            validate()
        except ConfigError as exc:
            raise ConfigError(f"{section}.{exc}") from None
    return obj


def read_yaml(path: str | Path, what: str = "params file") -> Any:
    """Parse a YAML file; missing, unreadable, binary or malformed is a one-line ``ConfigError``."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: {what} not found" + (" (it is a folder)" if path.is_dir() else ""))
    try:
        text = path.read_text(encoding="utf-8")
    except PermissionError:
        raise ConfigError(f"{path}: {what} not readable (permission denied)") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: {what} is not UTF-8 text") from None
    except OSError as exc:
        raise ConfigError(f"{path}: {what} not readable ({exc.strerror or type(exc).__name__})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ConfigError(f"{path}: not valid YAML{where}") from None


def check_sections(data: Mapping[Any, Any], source: str, extra: tuple[str, ...] = ()) -> None:
    """Every top-level key of a params mapping is a string naming a known section (or ``extra``)."""
    for key in data:
        if not isinstance(key, str):
            raise ConfigError(f"{source}: section names must be strings, got {key!r}")
        if key not in SECTIONS and key not in extra:
            close = difflib.get_close_matches(key, list(SECTIONS), n=1)
            hint = f"did you mean {close[0]!r}?" if close else f"known: {', '.join(SECTIONS)}"
            raise ConfigError(f"{source}: unknown section {key!r} ({hint})")


def load_params(path: str | Path = "params.yaml", extra: tuple[str, ...] = ()) -> dict[str, Any]:
    """Read params.yaml as a dict of sections; a missing, unreadable or malformed file, or an
    unknown section (not in ``SECTIONS`` or ``extra``), is a one-line ``ConfigError``."""
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of sections at the top level")
    check_sections(data, str(path), extra)
    return data


def load_registry(data: Mapping[str, Any] | None, section: str = "categories") -> dict[str, Category]:
    """The registry from params.yaml's ``categories`` mapping (None: ``BUILTIN``); one-line errors.

    The mapping is the whole registry (only the categories it names); an entry of a built-in
    name given in part keeps that built-in's other fields."""
    if data is None:
        return dict(BUILTIN)
    if not isinstance(data, Mapping):
        raise ConfigError(f"{section}: expected a mapping of category names, got {type(data).__name__}")
    out = {}
    for name, entry in data.items():
        check(isinstance(name, str) and name.isidentifier() and name.islower(), section,
              f"category names must be lower-case identifiers (file and stage names), got {name!r}")
        out[name] = from_dict(Category, entry, f"{section}.{name}", base=BUILTIN.get(name))  # a built-in keeps its own defaults
        for over, values in out[name].overrides.items():  # typos fail in every stage, not only in the one that reads them
            from_dict(section_class(over), values, f"{section}.{name}.overrides.{over}")
    check(bool(out), section, "must define at least one category")
    prefixes = [c.acronym_prefix for c in out.values() if c.acronym_prefix]
    dup = sorted({p for p in prefixes if prefixes.count(p) > 1})
    check(not dup, section, f"acronym_prefix {dup[0] if dup else ''!r} is used by two categories")
    return out


def load_base(params: Mapping[str, Any]) -> BaseConfig:
    """``base`` of a params mapping, with the ``categories`` registry (built-ins if absent)."""
    registry = load_registry(params.get("categories"))
    return from_dict(BaseConfig, params.get("base"), "base", base=BaseConfig(registry=registry))


def load_stage(path: str | Path, section: str, cls: type[T], category: str | None = None) -> tuple[BaseConfig, T]:
    """Load ``base`` (with the category registry) and the stage's own ``section`` from params.yaml.

    ``category``: the stage runs for that category (an unknown name is a one-line error); its
    registry entry's ``overrides[section]`` (``fgcore.categories.Category.overrides``) is merged
    over the section, key by key (a nested mapping keeps the section's other values)."""
    params = load_params(path, extra=(section,))
    base = load_base(params)
    if section not in params:
        raise ConfigError(f"{path}: missing section {section!r}")
    cfg = from_dict(cls, params.get(section), section)
    if category is not None:
        over = base.category(category).overrides.get(section)
        if over:
            cfg = from_dict(cls, over, f"categories.{category}.overrides.{section}", base=cfg)
    return base, cfg


def stage_seed(base: BaseConfig, stage: str, *extra: object) -> int:
    """A stable 63-bit seed for (root seed, stage, extra...), independent of Python's hash salt."""
    key = "/".join([str(base.seed), stage, *map(str, extra)]).encode()
    return int.from_bytes(hashlib.sha256(key).digest()[:8], "little") >> 1


def rng(base: BaseConfig, stage: str, *extra: object):
    """A seeded ``numpy.random.Generator`` for (stage, extra...): no global randomness."""
    return np.random.default_rng(stage_seed(base, stage, *extra))


def require_category(category: str, base: BaseConfig | None = None) -> Category:
    """The registry entry of ``category`` (``base.registry``, or the built-ins) or a one-line error."""
    registry = base.registry if base is not None else BUILTIN
    if category not in registry:
        raise ConfigError(f"category: unknown category {category!r} (params.yaml categories: {', '.join(registry)})")
    return registry[category]
