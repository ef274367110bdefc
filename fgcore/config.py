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
import math
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from fgcore.errors import ConfigError

T = TypeVar("T")

CATEGORIES = ("mug", "bowl", "bottle")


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
    """Categories the pipeline runs on."""

    def validate(self) -> None:
        check(self.threads >= 1, "threads", "must be >= 1")
        check(len(self.categories) >= 1, "categories", "must name at least one category")
        for c in self.categories:
            check(c in CATEGORIES, "categories", f"unknown category {c!r} (known: {', '.join(CATEGORIES)})")


def _coerce(value: Any, tp: Any, key: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(value, inner[0], key)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a mapping, got {type(value).__name__}")
        return from_dict(tp, value, key)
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


def from_dict(cls: type[T], data: dict[str, Any] | None, section: str) -> T:
    """Build the frozen dataclass ``cls`` from a mapping, naming ``section.key`` in errors.

    Unknown keys and ill-typed values raise ``ConfigError``; missing keys take the defaults;
    ``cls.validate()`` (if defined) runs last and its ``ConfigError`` key is prefixed.
    """
    data = dict(data or {})
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{section}.{unknown[0]}: unknown key (known: {', '.join(fields)})")
    kwargs = {}
    for name in fields:
        if name in data:
            kwargs[name] = _coerce(data[name], hints[name], f"{section}.{name}")
    try:
        obj = cls(**kwargs)
    except TypeError as exc:  # a required field without default
        raise ConfigError(f"{section}: {exc}") from None
    validate = getattr(obj, "validate", None)
    if validate is not None:
        try:
            validate()
        except ConfigError as exc:
            raise ConfigError(f"{section}.{exc}") from None
    return obj


def load_params(path: str | Path = "params.yaml") -> dict[str, Any]:
    """Read params.yaml as a dict; a missing or malformed file is a one-line ``ConfigError``."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: params file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ConfigError(f"{path}: not valid YAML{where}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of sections at the top level")
    return data


def load_stage(path: str | Path, section: str, cls: type[T]) -> tuple[BaseConfig, T]:
    """Load ``base`` and the stage's own ``section`` from params.yaml as typed configs."""
    params = load_params(path)
    base = from_dict(BaseConfig, params.get("base"), "base")
    if section not in params:
        raise ConfigError(f"{path}: missing section {section!r}")
    return base, from_dict(cls, params.get(section), section)


def stage_seed(base: BaseConfig, stage: str, *extra: object) -> int:
    """A stable 63-bit seed for (root seed, stage, extra...), independent of Python's hash salt."""
    import hashlib

    key = "/".join([str(base.seed), stage, *map(str, extra)]).encode()
    return int.from_bytes(hashlib.sha256(key).digest()[:8], "little") >> 1


def rng(base: BaseConfig, stage: str, *extra: object):
    """A seeded ``numpy.random.Generator`` for (stage, extra...): no global randomness."""
    import numpy as np

    return np.random.default_rng(stage_seed(base, stage, *extra))


def require_category(category: str) -> str:
    """Return ``category`` or raise a one-line error listing the known ones."""
    if category not in CATEGORIES:
        raise ConfigError(f"category: unknown category {category!r} (known: {', '.join(CATEGORIES)})")
    return category
