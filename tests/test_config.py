"""Typed configs: defaults, coercion, unknown keys and bad values named in one line."""

from __future__ import annotations

import dataclasses
import os

import pytest

from fgcore.config import SECTIONS, BaseConfig, check, from_dict, load_params, load_stage, rng, section_class, stage_seed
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


# ---- one source of defaults: the code's config classes and params.yaml agree -------------------

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _missing_fields(obj, data, key: str) -> list[str]:
    """Dotted names of the fields of the config ``obj`` that ``data`` (a params mapping) lacks."""
    out = []
    for f in dataclasses.fields(obj):
        if "section" in f.metadata:  # filled from another section (base.registry <- categories)
            continue
        value = getattr(obj, f.name)
        if not isinstance(data, dict) or f.name not in data:
            out.append(f"{key}.{f.name}")
        elif dataclasses.is_dataclass(value):
            out += _missing_fields(value, data[f.name], f"{key}.{f.name}")
    return out


def test_params_yaml_names_every_section_and_nothing_else():
    params = load_params(ROOT / "params.yaml")
    assert list(params) == list(SECTIONS)


@pytest.mark.parametrize("section", list(SECTIONS))
def test_code_defaults_equal_params_yaml(section):
    """Each config class's defaults are the embedded default profile, field for field: params.yaml
    spells every setting (none lives only in code) with the value the code would use."""
    cls = section_class(section)
    data = load_params(ROOT / "params.yaml")[section]
    if section == "categories":  # a mapping name -> Category: the built-ins, every field spelt
        from fgcore.categories import BUILTIN
        from fgcore.config import load_registry

        assert list(data) == list(BUILTIN)
        for name, spec in BUILTIN.items():
            assert _missing_fields(spec, data[name], f"categories.{name}") == []
        assert load_registry(data) == BUILTIN
        return
    if section == "gripper":  # a preset name: the code's default spec is that preset
        from fgcore.gripper import PRESETS, GripperSpec, load_gripper

        assert data in PRESETS and load_gripper(data) == GripperSpec()
        return
    assert _missing_fields(cls(), data, section) == []
    loaded = from_dict(cls, data, section)
    diffs = [f.name for f in dataclasses.fields(cls) if getattr(loaded, f.name) != getattr(cls(), f.name) and "section" not in f.metadata]
    assert diffs == [], f"{section}: params.yaml and the code's defaults disagree on {diffs}"


@dataclasses.dataclass(frozen=True)
class Parent:
    inner: Inner = Inner(k=5.0)
    other: Inner = dataclasses.field(default_factory=lambda: Inner(k=7.0))


def test_partial_nested_section_keeps_the_parents_defaults():
    cfg = from_dict(Parent, {"inner": {}, "other": {}}, "p")
    assert cfg == Parent()
    from fgcore.transfer.pipeline import TransferConfig

    fit = from_dict(TransferConfig, {"fit": {"lr": 2e-4}}, "transfer").fit
    assert fit.balance_validity is True and fit.iterations == 40 and fit.lr == 2e-4
    assert from_dict(TransferConfig, {"infer": {"n_points": 10}}, "transfer").infer.pregrasp_margin == 0.08


@pytest.mark.parametrize(
    "text, match",
    [
        ("augment: 5\n", r"^augment: expected a mapping, got int"),
        ("base: [mug]\n", r"^base: expected a mapping, got list"),
        ("base: {1: 2}\n", r"^base: keys must be strings, got 1"),
        ("base: {seed: 1}\n3: {}\n", r"section names must be strings, got 3"),
        ("predikt: {}\n", r"unknown section 'predikt' \(did you mean 'predict'\?\)"),
        ("base: {categories: [mug, mug]}\n", r"^base.categories: 'mug' is listed twice"),
        ("base: {sead: 1}\n", r"^base.sead: unknown key \(did you mean 'seed'\?\)"),
    ],
)
def test_bad_sections_are_one_line_errors(tmp_path, text, match):
    p = tmp_path / "params.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match) as exc:
        params = load_params(p)
        from_dict(BaseConfig, params.get("base"), "base")
        from_dict(section_class("augment"), params.get("augment"), "augment")
    assert "\n" not in str(exc.value)


def test_binary_and_unreadable_params_files(tmp_path):
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(bytes(range(256)))
    with pytest.raises(ConfigError, match=r"binary.yaml: params file is not UTF-8 text"):
        load_params(binary)
    with pytest.raises(ConfigError, match=r"params file not found \(it is a folder\)"):
        load_params(tmp_path)
    locked = tmp_path / "locked.yaml"
    locked.write_text("base: {}\n")
    locked.chmod(0)
    try:
        if os.access(locked, os.R_OK):
            pytest.skip("running as a user who can read any file (root)")
        with pytest.raises(ConfigError, match=r"locked.yaml: params file not readable \(permission denied\)"):
            load_params(locked)
    finally:
        locked.chmod(0o600)


# ---- per-category overrides of the training sections (categories.<c>.overrides) ---------------

def _params_with(tmp_path, overrides: str, section: str = "train_segmentation: {iterations: 400, lr: 0.001}"):
    p = tmp_path / "params.yaml"
    p.write_text(f"base: {{categories: [mug, bottle]}}\ncategories:\n  mug: {{overrides: {{}}}}\n  bottle: {{overrides: {overrides}}}\n{section}\n")
    return p


def test_a_category_override_changes_only_that_categorys_stage(tmp_path):
    from fgcore.primitives.config import TrainSegmentationConfig

    p = _params_with(tmp_path, "{train_segmentation: {iterations: 1200}}")
    _, plain = load_stage(p, "train_segmentation", TrainSegmentationConfig)
    _, mug = load_stage(p, "train_segmentation", TrainSegmentationConfig, "mug")
    _, bottle = load_stage(p, "train_segmentation", TrainSegmentationConfig, "bottle")
    assert plain == mug and (plain.iterations, plain.lr) == (400, 0.001)
    assert bottle == dataclasses.replace(plain, iterations=1200)  # the section's other values kept
    with pytest.raises(ConfigError, match=r"^category: unknown category 'cup'"):
        load_stage(p, "train_segmentation", TrainSegmentationConfig, "cup")


def test_a_nested_override_keeps_the_sections_other_nested_values(tmp_path):
    from fgcore.geometry.config import TrainCompletionConfig

    p = _params_with(tmp_path, "{train_completion: {iterations: 7, synth: {views_per_object: 2}}}",
                     "train_completion: {iterations: 50, lr: 0.002, synth: {depth_noise: 0.002}}")
    _, plain = load_stage(p, "train_completion", TrainCompletionConfig, "mug")
    _, bottle = load_stage(p, "train_completion", TrainCompletionConfig, "bottle")
    assert plain.synth.depth_noise == 0.002 and plain.synth.views_per_object != 2
    assert bottle == dataclasses.replace(plain, iterations=7, synth=dataclasses.replace(plain.synth, views_per_object=2))


@pytest.mark.parametrize(
    "overrides, match",
    [
        ("{transfer: {max_targets: 2}}", r"^categories.bottle.overrides: 'transfer' cannot be overridden per category"),
        ("{train_segmentation: 5}", r"^categories.bottle.overrides.train_segmentation: expected a mapping"),
        ("{train_segmentation: {iteratons: 5}}", r"^categories.bottle.overrides.train_segmentation.iteratons: unknown key \(did you mean 'iterations'\?\)"),
        ("{train_pose: {iterations: 0}}", r"^categories.bottle.overrides.train_pose.iterations: "),
        ("[1]", r"^categories.bottle.overrides: expected a mapping"),
    ],
)
def test_bad_overrides_fail_in_every_stage_in_one_line(tmp_path, overrides, match):
    """A bad override is an error wherever the registry is read (here: a stage of another section)."""
    p = _params_with(tmp_path, overrides, "augment: {}")
    with pytest.raises(ConfigError, match=match) as exc:
        load_stage(p, "augment", section_class("augment"))
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("profile", ["paper", "tiny"])
def test_a_profiles_training_settings_reach_every_category(tmp_path, profile):
    """A profile that sets a key of a training section must not be undone by a category's own
    override of it (the default mug's 1,200 segmentation steps against the paper's
    10,000 or the tiny profile's 30): the profile sets that category's override too."""
    import yaml

    from fgcore.categories import OVERRIDABLE
    from fgcore.config import read_yaml
    from fgcore.profiles import deep_merge, merged

    own = read_yaml(ROOT / "params" / f"{profile}.yaml")
    params = merged(profile, ROOT)
    p = tmp_path / "params.yaml"
    p.write_text(yaml.safe_dump(params))
    checked = 0
    for section in set(OVERRIDABLE) & set(own):
        cls = section_class(section)
        for name in params["categories"]:
            _, cfg = load_stage(p, section, cls, name)
            mine = own.get("categories", {}).get(name, {}).get("overrides", {}).get(section, {})
            # the profile's values (its own override of this category last) are already in force
            assert from_dict(cls, deep_merge(own[section], mine), section, base=cfg) == cfg, (profile, name, section)
            checked += 1
    assert checked
