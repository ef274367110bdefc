"""Typed configs: defaults, coercion, unknown keys and bad values named in one line."""

from __future__ import annotations

import dataclasses

import pytest

from fgcore.config import BaseConfig, check, from_dict, load_params, load_stage, rng, stage_seed
from fgcore.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class Inner:
    k: float = 1.0


@dataclasses.dataclass(frozen=True)
class Demo:
    n: int = 3
    lr: float = 1e-3
    name: str = "x"
    flag: bool = False
    sizes: tuple[int, ...] = (1, 2)
    inner: Inner = Inner()
    maybe: float | None = None

    def validate(self) -> None:
        check(self.n >= 1, "n", "must be >= 1")


def test_defaults_and_coercion():
    cfg = from_dict(Demo, {"lr": 1, "sizes": [4, 5], "inner": {"k": 2}, "maybe": 0.5}, "demo")
    assert cfg == Demo(lr=1.0, sizes=(4, 5), inner=Inner(2.0), maybe=0.5)
    assert isinstance(cfg.lr, float)


@pytest.mark.parametrize(
    "data, key",
    [
        ({"nn": 1}, "demo.nn"),
        ({"n": "3"}, "demo.n"),
        ({"n": True}, "demo.n"),
        ({"n": 0}, "demo.n"),
        ({"lr": float("nan")}, "demo.lr"),
        ({"sizes": 3}, "demo.sizes"),
        ({"inner": {"q": 1}}, "demo.inner.q"),
        ({"flag": "yes"}, "demo.flag"),
    ],
)
def test_bad_values_name_the_key(data, key):
    with pytest.raises(ConfigError) as exc:
        from_dict(Demo, data, "demo")
    msg = str(exc.value)
    assert msg.startswith(key + ":"), msg
    assert "\n" not in msg


def test_load_stage(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text("base: {seed: 3, categories: [mug]}\ndemo: {n: 5}\n")
    base, cfg = load_stage(p, "demo", Demo)
    assert base == BaseConfig(seed=3, threads=2, categories=("mug",)) and cfg.n == 5
    p.write_text("base: {categories: [cup]}\ndemo: {}\n")
    with pytest.raises(ConfigError, match=r"^base.categories: unknown category 'cup'"):
        load_stage(p, "demo", Demo)
    with pytest.raises(ConfigError, match="missing section 'other'"):
        p.write_text("base: {}\n")
        load_stage(p, "other", Demo)


def test_bad_params_files(tmp_path):
    with pytest.raises(ConfigError, match="params file not found"):
        load_params(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("base: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_params(bad)


def test_seeds_are_stable_and_distinct():
    base = BaseConfig(seed=1)
    assert stage_seed(base, "a", 1) == stage_seed(BaseConfig(seed=1), "a", 1)
    assert stage_seed(base, "a", 1) != stage_seed(base, "a", 2) != stage_seed(base, "b", 1)
    assert rng(base, "a").random() == rng(base, "a").random()
