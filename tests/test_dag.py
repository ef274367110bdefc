"""dvc.yaml agrees with the code: each stage's code deps are exactly what its driver imports.

A stage reruns when a file it depends on changes, so its ``deps`` must cover every ``fgcore``
module its ``stages/<name>.py`` imports (transitively, including imports inside functions and
the deferred ``lazy("fgcore....")`` ones of ``fgcore.lazy``), and list nothing it does not import.
The test names the missing and the superfluous entries.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


def _module_file(name: str) -> Path | None:
    """The file of module ``fgcore.a.b`` (``fgcore/a/b.py`` or ``fgcore/a/b/__init__.py``)."""
    base = ROOT.joinpath(*name.split("."))
    for p in (base.with_suffix(".py"), base / "__init__.py"):
        if p.is_file():
            return p
    return None


def lazy_imports(tree: ast.Module) -> set[str]:
    """Module names of the ``lazy("...")`` calls in ``tree`` (``from fgcore.lazy import lazy [as x]``)."""
    names = {a.asname or a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module == "fgcore.lazy"
             for a in n.names if a.name == "lazy"}
    return {c.args[0].value for c in ast.walk(tree) if isinstance(c, ast.Call) and isinstance(c.func, ast.Name)
            and c.func.id in names and c.args and isinstance(c.args[0], ast.Constant) and isinstance(c.args[0].value, str)}


def _imports(path: Path, deferred: bool = True) -> set[str]:
    """Names of the ``fgcore`` modules ``path`` imports anywhere (top level or in functions) and,
    with ``deferred``, those it names in ``lazy("...")``."""
    tree = ast.parse(path.read_text())
    out: set[str] = {m for m in lazy_imports(tree) if m.split(".")[0] == "fgcore"} if deferred else set()
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "fgcore"}
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join([*parts, mod] if mod else parts)
            if mod.split(".")[0] != "fgcore":
                continue
            out.add(mod)
            out |= {f"{mod}.{a.name}" for a in node.names if _module_file(f"{mod}.{a.name}")}
    # importing fgcore.a.b runs fgcore/__init__.py and fgcore/a/__init__.py too
    return {".".join(m.split(".")[:i]) for m in out for i in range(1, len(m.split(".")) + 1)}


def import_closure(entry: Path) -> set[Path]:
    """Every fgcore file reached from ``entry`` through imports, relative to the root."""
    seen: set[Path] = set()
    todo = [entry]
    init = ROOT / "fgcore" / "__init__.py"
    while todo:
        path = todo.pop()
        # fgcore/__init__.py runs with every fgcore import; its deferred GraspPredictor loads on attribute access only
        for mod in _imports(path, deferred=path != init):
            f = _module_file(mod)
            if f is not None and f not in seen:
                seen.add(f)
                todo.append(f)
    return {p.relative_to(ROOT) for p in seen}


def _stages() -> dict:
    return yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]


@pytest.mark.parametrize("name", list(_stages()))
def test_stage_code_deps_match_the_import_graph(name):
    # artifacts/ and params/ entries are data the stage reads (params/sim_split.yaml: the real set's halves), not code
    deps = [Path(d) for d in _stages()[name]["deps"] if not d.startswith(("artifacts/", "params/"))]
    driver = Path("stages") / f"{name}.py"
    assert driver in deps, f"{name}: deps must list {driver}"
    used = import_closure(ROOT / driver) - {Path("fgcore/__init__.py")}
    covered = lambda f: any(f == d or d in f.parents for d in deps)  # noqa: E731
    missing = sorted(str(f) for f in used if not covered(f))
    unused = sorted(str(d) for d in deps if d != driver and not any(f == d or d in f.parents for f in used))
    assert not missing, f"dvc.yaml stage {name}: deps lack {missing}"
    assert not unused, f"dvc.yaml stage {name}: deps list {unused}, which stages/{name}.py never imports"


@pytest.mark.parametrize("name", list(_stages()))
def test_stage_params_are_the_sections_its_driver_reads(name):
    """Params deps per key: the sections ``stages/<name>.py`` loads (``load_stage(_, section, _)``
    and ``params.get(section)``) and single ``base`` keys, never all of ``base`` (changing ``threads``
    must not rerun the dataset stages)."""
    import dataclasses

    from fgcore.config import SECTIONS, BaseConfig

    listed = _stages()[name]["params"]
    assert "base" not in listed, f"{name}: list the base keys it reads (base.seed, ...), not all of base"
    base_keys = {p.split(".", 1)[1] for p in listed if p.startswith("base.")}
    assert base_keys <= {f.name for f in dataclasses.fields(BaseConfig)}, f"{name}: unknown base keys {base_keys}"
    tree = ast.parse((ROOT / "stages" / f"{name}.py").read_text())
    read = set()
    for call in (n for n in ast.walk(tree) if isinstance(n, ast.Call)):
        fn = call.func.id if isinstance(call.func, ast.Name) else call.func.attr if isinstance(call.func, ast.Attribute) else ""
        args = call.args[1:2] if fn == "load_stage" else call.args[:1] if fn == "get" else []
        read |= {a.value for a in args if isinstance(a, ast.Constant) and a.value in SECTIONS}
    registry = {p for p in listed if p.split(".")[0] == "categories"}
    per_category = "matrix" in _stages()[name]
    assert registry == ({"categories.${item.category}"} if per_category else {"categories"}), (
        f"{name}: every stage reads the category registry (load_base): list its own entry "
        "(categories.${item.category}) in a per-category stage, else all of categories")
    others = {p for p in listed if not p.startswith("base.")} - registry
    assert read - {"base"} == others, f"{name}: params deps != sections read"


CONTRACTS = ["fgcore/errors.py", "fgcore/categories.py", "fgcore/config.py", "fgcore/artifacts.py", "fgcore/schemas.py",
             "fgcore/checkpoint.py", "fgcore/transforms.py", "fgcore/gripper.py", "fgcore/profiles.py", "fgcore/lazy.py"]
"""The contracts layer (docs/DESIGN.md): what stages agree on; imports nothing above it."""


@pytest.mark.parametrize("module", CONTRACTS)
def test_contracts_import_only_contracts(module):
    used = import_closure(ROOT / module) - {Path("fgcore/__init__.py")}
    assert {str(p) for p in used} <= set(CONTRACTS), f"{module} imports {sorted(str(p) for p in used if str(p) not in CONTRACTS)}"


def test_contracts_load_without_torch():
    import subprocess
    import sys

    mods = ", ".join(m[:-3].replace("/", ".") for m in CONTRACTS)
    code = f"import sys, {mods}; bad = [m for m in ('torch', 'open3d', 'pybullet') if m in sys.modules]; print(bad); sys.exit(bool(bad))"
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
