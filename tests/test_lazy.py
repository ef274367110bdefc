"""``fgcore.lazy``: the one place where imports are deferred.

The registry ``DEFERRED`` is the complete list (every ``lazy("...")`` in ``fgcore`` names a
registered module and every registered module is used), a proxy imports its module on the first
attribute access only, and the light modules stay light. No import statement inside a function
is ``tests/test_style.py``'s rule.
"""

from __future__ import annotations

import ast
import pickle
import subprocess
import sys
from pathlib import Path

import pytest

from fgcore.lazy import DEFERRED, LazyModule, lazy

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted((ROOT / "fgcore").rglob("*.py"))


def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def _lazy_calls(tree: ast.Module) -> list[ast.Call]:
    """The calls of ``lazy`` (under any name ``from fgcore.lazy import lazy as ...`` binds) in ``tree``."""
    names = {a.asname or a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module == "fgcore.lazy"
             for a in n.names if a.name == "lazy"}
    return [c for c in ast.walk(tree) if isinstance(c, ast.Call) and isinstance(c.func, ast.Name) and c.func.id in names]


def _where(path: Path, node: ast.AST) -> str:
    return f"{path.relative_to(ROOT)}:{node.lineno}"


def test_the_scan_finds_lazy_calls():
    assert sum(len(_lazy_calls(_tree(p))) for p in SOURCES) > 30  # a renamed function must not pass vacuously


def test_every_lazy_call_names_one_registered_module_at_module_top():
    bad = []
    for path in SOURCES:
        tree = _tree(path)
        top = {id(n.value) for n in tree.body if isinstance(n, ast.Assign) and len(n.targets) == 1 and isinstance(n.targets[0], ast.Name)}
        for call in _lazy_calls(tree):
            arg = call.args[0] if len(call.args) == 1 and not call.keywords else None
            if not (isinstance(arg, ast.Constant) and isinstance(arg.value, str)):
                bad.append(f"{_where(path, call)}: lazy() takes one string literal")
            elif arg.value not in DEFERRED:
                bad.append(f"{_where(path, call)}: {arg.value!r} is not in fgcore.lazy.DEFERRED")
            elif id(call) not in top:
                bad.append(f"{_where(path, call)}: lazy({arg.value!r}) must be a module-level `name = lazy(...)`")
    assert not bad, "\n".join(bad)


def test_every_registered_module_is_used():
    used = {c.args[0].value for p in SOURCES for c in _lazy_calls(_tree(p)) if c.args and isinstance(c.args[0], ast.Constant)}
    assert set(DEFERRED) - used == set(), "registered in fgcore.lazy.DEFERRED but never lazy()-imported"


def test_every_reason_is_one_line():
    assert all(isinstance(why, str) and why.strip() and "\n" not in why for why in DEFERRED.values())


def test_lazy_imports_only_the_standard_library():
    """fgcore.lazy is imported by the contracts and the CLI: it must load nothing itself."""
    tree = ast.parse((ROOT / "fgcore" / "lazy.py").read_text(encoding="utf-8"))
    mods = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    mods |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert mods <= {"__future__", "atexit", "importlib", "sys", "types"}, mods  # not even typing (~3 ms on `import fgcore`)


def test_unknown_name_is_an_error_naming_it():
    with pytest.raises(ValueError, match=r"'no_such\.module' is not a registered deferred import"):
        lazy("no_such.module")


def test_one_proxy_per_name_and_pickled_by_name():
    proxy = lazy("threadpoolctl")
    assert lazy("threadpoolctl") is proxy
    assert isinstance(proxy, LazyModule) and proxy.__name__ == "threadpoolctl"
    assert pickle.loads(pickle.dumps(proxy)) is proxy


def _run(code: str) -> None:
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr


def test_the_proxy_imports_on_first_attribute_access_only():
    """A stdlib module nothing imports at start-up (registered for the test): not in sys.modules
    until an attribute is read; then the real module's values, copied into the proxy; setting an
    attribute sets the real module's; a submodule imported later is found through the proxy."""
    _run("""
import sys
from fgcore import lazy as L
L.DEFERRED.update(colorsys="test", email="test")
assert "colorsys" not in sys.modules and "email" not in sys.modules
c = L.lazy("colorsys")
assert c.__name__ == "colorsys" and c.__doc__ == "test" and repr(c).endswith("(not loaded)>")  # no import yet
assert "colorsys" not in sys.modules
f = c.rgb_to_hsv
real = sys.modules["colorsys"]
assert f is real.rgb_to_hsv and c.rgb_to_hsv(1.0, 0.0, 0.0) == real.rgb_to_hsv(1.0, 0.0, 0.0)
assert "hls_to_rgb" in vars(c) and vars(c)["ONE_THIRD"] == real.ONE_THIRD  # copied: later lookups are plain
assert L.loaded(c) is real and L.loaded(real) is real
c.extra = 1
assert real.extra == 1 and c.extra == 1
e = L.lazy("email")
e.message_from_string("a: b\\n\\n")
import email.mime  # noqa: E402 (imported after the proxy loaded email)
assert e.mime is sys.modules["email.mime"]
L._unload()  # at exit: the proxies forget their copies (and load again if used after)
assert repr(c).endswith("(not loaded)>") and "hls_to_rgb" not in vars(c) and c.__name__ == "colorsys"
assert c.rgb_to_hsv is real.rgb_to_hsv
""")


def test_missing_module_is_an_import_error_at_first_use():
    _run("""
from fgcore import lazy as L
L.DEFERRED["no_such_module_here"] = "test"
m = L.lazy("no_such_module_here")  # no error yet
try:
    m.anything
except ModuleNotFoundError as exc:
    assert "no_such_module_here" in str(exc)
else:
    raise AssertionError("no error")
""")


def test_pyplot_loads_after_the_agg_backend():
    """matplotlib.use("Agg") runs before pyplot is imported, whatever backend was configured."""
    _run("""
import sys
import matplotlib
matplotlib.rcParams["backend"] = "svg"
from fgcore.lazy import lazy
plt = lazy("matplotlib.pyplot")
assert "matplotlib.pyplot" not in sys.modules
plt.figure
assert "matplotlib.pyplot" in sys.modules and matplotlib.get_backend().lower() == "agg", matplotlib.get_backend()
""")


def test_open3d_loads_without_open3d_ml():
    """The placeholders keep Open3D-ML (and the scikit-learn it imports) and the Plotly viewer (dash,
    pandas) out; what fgcore uses of open3d works (its offscreen renderer's module included), and
    the placeholders answer any use with an error naming them."""
    _run("""
import sys
import numpy as np
from fgcore.lazy import lazy
o3d = lazy("open3d")
box = o3d.geometry.TriangleMesh.create_box(0.1, 0.1, 0.1)
assert len(box.simplify_quadric_decimation(8).triangles) <= 8
scene = o3d.t.geometry.RaycastingScene()
scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(box))
rays = o3d.core.Tensor(np.array([[0.05, 0.05, 1.0, 0.0, 0.0, -1.0]], np.float32))
assert abs(scene.cast_rays(rays)["t_hit"].numpy()[0] - 0.9) < 1e-5
assert "sklearn" not in sys.modules and "open3d.ml" in sys.modules
assert getattr(sys.modules["open3d.ml"], "__file__", None) is None  # a module without it, as torch._dynamo reads it
try:
    sys.modules["open3d.ml"].datasets
except AttributeError as exc:
    assert "placeholder" in str(exc)
else:
    raise AssertionError("the placeholder gave an attribute")
assert "dash" not in sys.modules and "pandas" not in sys.modules
assert o3d.visualization.rendering.OffscreenRenderer is not None
try:
    o3d.visualization.draw_plotly([box])
except RuntimeError as exc:
    assert "placeholder" in str(exc) and "draw_plotly" in str(exc)
else:
    raise AssertionError("the draw_plotly stand-in drew")
import torch
torch.optim.Adam(torch.nn.Linear(2, 2).parameters())  # imports torch._dynamo, which walks sys.modules
""")


HEAVY = ("torch", "open3d", "matplotlib", "pybullet", "ray", "sklearn", "dvc", "dvclive")
LIGHT = {
    "fgcore": HEAVY + ("numpy", "fgcore.predict"),
    "fgcore.schemas": HEAVY,
    "fgcore.cli": HEAVY + ("fgcore.predict", "fgcore.config", "fgcore.evaluation.run"),  # `funcgrasp --help`
    "fgcore.predict": HEAVY + ("fgcore.transfer.pipeline", "fgcore.viz.scene"),
    "fgcore.labelling": HEAVY + ("fgcore.sim",),
    "fgcore.views": HEAVY + ("scipy.ndimage", "mcap", "foxglove"),
}
"""Module -> what importing it must not load (tests/test_dag.py checks the contracts)."""


@pytest.mark.parametrize("module", list(LIGHT))
def test_light_imports_stay_light(module):
    _run(f"""
import sys
import {module}
bad = [m for m in {LIGHT[module]!r} if m in sys.modules]
assert not bad, f"import {module} loaded {{bad}}"
""")


def test_a_blocked_import_is_an_import_error_that_says_why_and_pyarrow_goes_on_without_it():
    """``blocked_import``: in a fresh interpreter, pandas blocked, ``import pandas`` fails naming
    the reason, pyarrow still builds arrays from NumPy (it asks pandas only whether they are
    pandas objects); after the block pandas imports again; an imported module is never blocked."""
    code = (
        "import sys, numpy as np\n"
        "from fgcore.lazy import blocked_import\n"
        "with blocked_import('pandas', 'a test') as blocked:\n"
        "    assert blocked\n"
        "    import pyarrow as pa\n"
        "    assert pa.array(np.arange(3)).to_pylist() == [0, 1, 2]\n"
        "    assert 'pandas' not in sys.modules\n"
        "    try:\n"
        "        import pandas\n"
        "    except ImportError as e:\n"
        "        assert 'a test' in str(e) and 'blocked_import' in str(e), e\n"
        "    else:\n"
        "        raise AssertionError('pandas imported')\n"
        "import pandas\n"
        "with blocked_import('numpy', 'already imported') as blocked:\n"
        "    assert not blocked\n"
        "    import numpy\n"
    )
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
