"""The size rule of the code: no module in ``fgcore/`` or ``stages/`` over 500 lines, no function
(or method, nested ones included) over 80 lines, counted from its ``def`` line to its last line
(``ast``: ``end_lineno - lineno + 1``; decorators not counted). The import rule: no import
statement inside a function in ``fgcore/``; a deliberately deferred import is a module-level
``name = lazy("module")`` of ``fgcore.lazy``, the one place that imports later (``stages/``
drivers import inside ``main``, docs/DESIGN.md). The tests list every offender."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("fgcore", "stages")
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80


def _sources() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def _long_functions(path: Path) -> list[str]:
    """``path:line name (n lines)`` for each function of ``path`` over the limit."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            n = node.end_lineno - node.lineno + 1
            if n > MAX_FUNCTION_LINES:
                out.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({n} lines)")
    return out


def test_the_packages_have_sources():
    assert len(_sources()) > 20  # the globs find the code (a moved folder must not pass vacuously)


def test_no_module_over_500_lines():
    long = []
    for p in _sources():
        n = len(p.read_text(encoding="utf-8").splitlines())
        if n > MAX_MODULE_LINES:
            long.append(f"{p.relative_to(ROOT)} ({n} lines)")
    assert not long, f"modules over {MAX_MODULE_LINES} lines: " + ", ".join(long)


def test_no_function_over_80_lines():
    long = [entry for p in _sources() for entry in _long_functions(p)]
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines: " + ", ".join(long)


def _function_imports(path: Path, root: Path = ROOT) -> list[str]:
    """``path:line statement`` for each import statement inside a function (or lambda) of ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = []
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            out += [f"{path.relative_to(root)}:{n.lineno} {ast.unparse(n)}" for n in ast.walk(fn) if isinstance(n, (ast.Import, ast.ImportFrom))]
    return sorted(set(out))


def test_no_import_inside_a_function_in_fgcore():
    lazy = ROOT / "fgcore" / "lazy.py"
    found = [entry for p in sorted((ROOT / "fgcore").rglob("*.py")) if p != lazy for entry in _function_imports(p)]
    assert not found, "imports inside functions (import at module top, or defer with fgcore.lazy): " + ", ".join(found)


def test_the_import_scan_finds_function_imports(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("import os\n\nclass A:\n    def f(self):\n        def g():\n            from os import path\n        import sys\n")
    assert _function_imports(f, tmp_path) == ["m.py:6 from os import path", "m.py:7 import sys"]
