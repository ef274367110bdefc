"""The one place where fgcore defers an import: ``name = lazy("dotted.module")`` at a module's top.

Every other import in ``fgcore`` is at module top (``tests/test_lazy.py`` checks it). A module
that must not load a heavy optional dependency when it is imported (the CLI's start-up, the
torch-free contracts, a plot written only on request) names it at its top::

    from fgcore.lazy import lazy

    torch = lazy("torch")                # nothing imported yet
    messages = lazy("foxglove.messages")

    def f():
        return torch.zeros(3), messages.Timestamp(sec=0, nsec=0)   # imported here, once

``lazy(name)`` returns a :class:`LazyModule`, a ``types.ModuleType`` whose ``__getattr__``
imports the real module with ``importlib.import_module`` on the first attribute access and then
copies its attributes into the proxy, so later lookups are plain attribute lookups (an attribute
the module gains later, e.g. a submodule imported afterwards, is fetched from it and cached on
first use; setting an attribute sets it on the real module). Until then nothing is imported and
``name`` is not in ``sys.modules``. The copy is taken once: a global that the module itself
rebinds later would read stale through the proxy (fgcore reads functions, classes, constants
and submodules through them, none rebound). At interpreter exit the proxies drop their copies
(``_unload``): like the function-level imports they replace, they keep nothing alive into the
teardown. ``loaded(proxy)`` imports at a chosen place where the import statement's position
mattered (before a broad ``try``, or before a timed step). ``DEFERRED`` lists every deferred
module with why; ``lazy`` of any other name is an error, so the registry is the complete list
(``tests/test_lazy.py`` checks both ways).

Why not ``importlib.util.LazyLoader``: it must find the module's spec at once (which imports
the parent packages, and fails when an optional package such as ``mcap_ros2`` is absent), it
puts the not-yet-executed module in ``sys.modules`` (a library that tests ``"torch" in
sys.modules`` would then load it, and the light-import checks could no longer tell), and its
documentation excludes extension modules (``pybullet``: their loader creates the module
itself). A proxy that calls ``import_module`` is the import statement run later: the same real
module, its import errors at the first use, ``sys.modules`` unchanged before then. A proxy
pickles by name (``lazy(name)`` again on the other side, e.g. in a Ray task).

Special cases: ``matplotlib.pyplot`` is imported only after ``matplotlib.use("Agg")`` (the
headless backend, which the plotting functions selected before importing pyplot and
``fgcore.viz.plots`` selects at its top); ``open3d`` is imported with a placeholder in place of
``open3d.ml`` (Open3D-ML, which its ``__init__`` imports unconditionally and fgcore never uses: ~1 s).
The reverse, ``with blocked_import(name, why):``, keeps a library from importing ``name`` for
nothing inside a command's work (pandas, which pyarrow imports to ask whether an array is a
pandas object: ``funcgrasp predict``).
"""

from __future__ import annotations

import atexit
import importlib
import sys
import types

_HEAVY = "heavy optional dependency"
_CLI = "CLI start-up: `funcgrasp --help` imports"
_TORCH = "it imports torch; `import fgcore.predict` (the Python API, the CLI's predict) loads no torch"

DEFERRED: dict[str, str] = {
    # third-party packages
    "PIL.Image": f"{_HEAVY} (PIL); only reading or writing PNG files needs it (fgcore.observation, the predict demo)",
    "coacd": f"{_HEAVY} (a native convex decomposition); needed on a decomposition cache miss only",
    "dvc.api": f"{_HEAVY} (dvc, ~0.35 s); only `funcgrasp experiments` reads `dvc exp show`",
    "dvclive": f"{_HEAVY}: it imports dvc and its logging set-up; only training curves need it (fit_primitives never does)",
    "foxglove.messages": "optional dependency (foxglove SDK, a native extension), loaded when a scene or recording is written",
    "h5py": f"{_HEAVY}; fgcore.predict needs it only for the ACRONYM .h5 export of its grasps",
    "matplotlib.colors": f"{_HEAVY} (matplotlib); only the primitives' plot colours need it",
    "matplotlib.pyplot": f"{_HEAVY} (matplotlib, ~1 s); plots are drawn on request; matplotlib.use('Agg') runs first",
    "mcap.decoder": "optional dependency (mcap), loaded when a recording is read; fgcore.views stays light",
    "mcap.exceptions": "optional dependency (mcap), loaded when a recording is read; fgcore.views stays light",
    "mcap.reader": "optional dependency (mcap), loaded when a recording is read; fgcore.views stays light",
    "mcap.writer": "optional dependency (mcap), loaded when writing starts; fgcore.viz.mcap_out stays stdlib-only",
    "mcap_protobuf.decoder": "optional dependency (mcap_protobuf), loaded when a recording is read; fgcore.views stays light",
    "mcap_ros2.decoder": "optional dependency (mcap_ros2), may be absent: ROS 2 recordings are decoded when it is installed",
    "mcap_ros2.writer": f"{_HEAVY} (mcap_ros2); only the ros2 export of predicted grasps needs it",
    "open3d": f"{_HEAVY} (~3 s to import); modules also used without it (mesh helpers, plots, the predict API) stay light",
    "pybullet": "importing it prints a banner, and only a simulation world needs it",
    "pybullet_utils.bullet_client": "with pybullet (its package): only a simulation world needs it",
    "scipy.ndimage": f"{_HEAVY} (scipy.ndimage, ~0.3 s), which fgcore.views does not otherwise import",
    "skimage.measure": "optional dependency (scikit-image), needed for the marching cubes only",
    "sklearn.cluster": f"{_HEAVY} (scikit-learn); only the sklearn Mean Shift engine needs it",
    "sklearn.metrics": f"{_HEAVY} (scikit-learn); only the NSGF evaluation (validity AUC) needs it",
    "threadpoolctl": "optional dependency (with scikit-learn); only the sklearn Mean Shift engine needs it",
    "torch": f"{_HEAVY} (~2 s); the contracts, the gripper model, the targets, the mesh metrics and fgcore.predict stay torch-free",
    # fgcore modules
    "fgcore.config": f"{_CLI} fgcore.experiments_cli, whose command alone needs it (yaml, numpy)",
    "fgcore.dataset.procedural": "it imports trimesh and scipy; the predict demo loads it when it makes an object",
    "fgcore.evaluation.experiments": f"{_CLI} fgcore.experiments_cli, whose command alone needs it (pyarrow)",
    "fgcore.evaluation.run": f"{_CLI} fgcore.experiments_cli, whose command alone needs it (pyarrow, trimesh, scipy)",
    "fgcore.geometry.field": _TORCH,
    "fgcore.geometry.infer": "it imports torch; the ACRONYM mesh helpers of fgcore.geometry.real need none",
    "fgcore.geometry.train": _TORCH,
    "fgcore.nsgf.infer": _TORCH,
    "fgcore.predict": f"{_CLI} fgcore.predict_cli, whose command alone needs it (trimesh, scipy, pyarrow)",
    "fgcore.predict.api": "`import fgcore` stays light; `fgcore.GraspPredictor` loads it (fgcore.predict: trimesh, scipy, pyarrow)",
    "fgcore.predict.outputs": f"{_CLI} fgcore.predict_cli, whose command alone needs it (with fgcore.predict)",
    "fgcore.predict.settings": f"{_CLI} fgcore.predict_cli, whose command alone needs it (with fgcore.predict)",
    "fgcore.primitives.segnet": f"{_TORCH}; fgcore.primitives.infer is otherwise numpy-only",
    "fgcore.sim": "it imports trimesh, scipy and pyarrow; antipodal sampling and the scoring helpers need none of them",
    "fgcore.sim.ray_runner": "it imports ray; only the Ray runner ($FUNCGRASP_RUNNER=ray) needs it, the local default never pays it",
    "fgcore.transfer.pipeline": _TORCH,
    "fgcore.transfer.run": _TORCH,
    "fgcore.viz.plots": "it imports matplotlib (pyplot) at its top; its PNGs are written on request",
    "fgcore.viz.scene": "it imports mcap and mcap_protobuf at its top; fgcore.predict writes scene.mcap in write_outputs only",
}
"""Every module imported through ``lazy``: dotted name -> why it is deferred (one line)."""


def _agg_backend() -> None:
    importlib.import_module("matplotlib").use("Agg")


def _placeholder(name: str, why: str, names: tuple[str, ...] = ()) -> None:
    """Put a placeholder module ``name`` into ``sys.modules`` (unless the real one is loaded): any
    attribute read is an AttributeError that says why (an AttributeError, as for any module lacking
    a name: torch._dynamo reads ``__file__`` of every module loaded); each of ``names`` is a
    function that raises the same message when called (for a ``from name import ...`` in the
    importer)."""
    if name in sys.modules:
        return
    placeholder = types.ModuleType(name, f"placeholder: fgcore.lazy skips {name}'s import ({why})")
    msg = f"{name}: not loaded in fgcore (fgcore.lazy puts a placeholder in its place: {why}); import it before fgcore uses open3d"

    def _missing(attr: str):
        raise AttributeError(f"{msg} (reading .{attr})")

    def _stub(*_args, **_kwargs):
        raise RuntimeError(msg)

    placeholder.__getattr__ = _missing
    for n in names:
        setattr(placeholder, n, _stub)
    sys.modules[name] = placeholder


def _open3d_without_ml() -> None:
    """open3d's ``__init__`` imports ``open3d.ml`` unconditionally: Open3D-ML's dataset classes,
    which import scikit-learn (~1 s of open3d's 2.8-3.0 s import on this machine); and
    ``open3d.visualization`` imports its Plotly viewer (``draw_plotly``: dash, plotly, pandas,
    0.4-1.0 s measured 22 Dec 2026 under load). fgcore uses neither, so placeholder modules stand
    in for them, unless open3d is already imported."""
    if "open3d" in sys.modules:
        return
    _placeholder("open3d.ml", "Open3D-ML, unused by fgcore, ~1 s")
    _placeholder("open3d.visualization.draw_plotly", "the Plotly viewer, unused by fgcore, dash and pandas",
                 ("draw_plotly", "draw_plotly_server"))


class _Blocked:
    """A ``sys.meta_path`` finder under which ``import name`` (for ``name`` in ``names``) is an
    ImportError that says why (see ``blocked_import``)."""

    def __init__(self, names: dict[str, str]) -> None:
        self.names = names

    def find_spec(self, name: str, path=None, target=None):
        if name in self.names:
            raise ImportError(f"{name}: not imported here (fgcore.lazy.blocked_import: {self.names[name]})", name=name)
        return None


_BLOCKED = _Blocked({})


class blocked_import:  # noqa: N801 (used as a function: ``with blocked_import(name, why):``)
    """Context manager: within the block ``import name`` is an ImportError saying ``why`` (unless
    ``name`` is already imported: then nothing changes); ``with ... as blocked`` tells which.

    For a command's own work, where a library would import ``name`` for nothing: pyarrow imports
    pandas at its first ``pa.array`` of a NumPy array to ask whether it is a pandas object, and
    goes on without it when the import fails (``funcgrasp predict``: 0.3 s a frame). A library
    that needs ``name`` inside the block fails at its import, naming this. pyarrow remembers the
    failed import for the rest of the process (its ``to_pandas`` then raises). A class, not
    ``contextlib``: this module imports nothing beyond the few standard modules it has."""

    def __init__(self, name: str, why: str) -> None:
        self.name, self.why, self.blocked = name, why, False

    def __enter__(self) -> bool:
        self.blocked = self.name not in sys.modules and self.name not in _BLOCKED.names
        if self.blocked:
            _BLOCKED.names[self.name] = self.why
            if _BLOCKED not in sys.meta_path:
                sys.meta_path.insert(0, _BLOCKED)
        return self.blocked

    def __exit__(self, *exc) -> None:
        if self.blocked:
            del _BLOCKED.names[self.name]
            if not _BLOCKED.names and _BLOCKED in sys.meta_path:
                sys.meta_path.remove(_BLOCKED)


_BEFORE = {"matplotlib.pyplot": _agg_backend, "open3d": _open3d_without_ml}
"""Called once before the module is imported (by its first attribute access)."""

_MODULE = "__lazy_module__"  # the proxy's own key for the real module, once loaded


def _load(proxy: LazyModule) -> types.ModuleType:
    """Import the real module of ``proxy`` (once) and copy its attributes into the proxy."""
    module = proxy.__dict__.get(_MODULE)
    if module is None:
        name = proxy.__dict__["__name__"]
        if name in _BEFORE:
            _BEFORE[name]()
        module = importlib.import_module(name)
        proxy.__dict__.update(vars(module))
        proxy.__dict__[_MODULE] = module
    return module


class LazyModule(types.ModuleType):
    """A stand-in for module ``name`` that imports it on the first attribute access.

    Its methods are dunders only: the copied attributes of the real module (which may include a
    ``_load`` of its own) live in the instance dict and would shadow ordinary method names."""

    def __init__(self, name: str) -> None:
        super().__init__(name, DEFERRED[name])

    def __getattr__(self, attr: str) -> object:
        # Called only when the proxy's dict lacks ``attr``: before the load every attribute
        # (ModuleType's own __name__, __doc__, __spec__, ... aside), after it one the module gained since.
        value = getattr(_load(self), attr)
        self.__dict__[attr] = value
        return value

    def __setattr__(self, attr: str, value: object) -> None:
        setattr(_load(self), attr, value)
        self.__dict__[attr] = value

    def __delattr__(self, attr: str) -> None:
        delattr(_load(self), attr)
        self.__dict__.pop(attr, None)

    def __reduce__(self):
        return lazy, (self.__dict__["__name__"],)  # pickled by name (e.g. in a Ray task's globals)

    def __repr__(self) -> str:
        state = "loaded" if _MODULE in self.__dict__ else "not loaded"
        return f"<lazy module {self.__dict__['__name__']!r} ({state})>"


def loaded(proxy: types.ModuleType) -> types.ModuleType:
    """Import ``proxy``'s module now and return it (a real module is returned as it is): where the
    first use sits inside a broad ``try`` (a missing package stays an ``ImportError``, not the
    ``except``'s message) or inside a timed step (the import is not counted in it)."""
    return _load(proxy) if isinstance(proxy, LazyModule) else proxy


_PROXIES: dict[str, LazyModule] = {}


@atexit.register
def _unload() -> None:
    """At interpreter exit, before modules are torn down: the proxies drop what they copied.

    A function-level import kept nothing alive; copies held by module-level proxies would keep
    modules (e.g. ``pybullet``, in the copy of ``pybullet_utils.bullet_client``) alive into the
    teardown, whose clearing of their globals then breaks the ``__del__`` of objects still using
    them (a cached simulator's BulletClient)."""
    for name, proxy in _PROXIES.items():
        proxy.__dict__.clear()
        types.ModuleType.__init__(proxy, name, DEFERRED.get(name))


def lazy(name: str) -> LazyModule:
    """The proxy of module ``name`` (one per name), which must be registered in ``DEFERRED``."""
    if name not in DEFERRED:
        raise ValueError(f"fgcore.lazy: {name!r} is not a registered deferred import; add it to DEFERRED in fgcore/lazy.py "
                         "with a one-line reason, or import it at module top")
    if name not in _PROXIES:
        _PROXIES[name] = LazyModule(name)
    return _PROXIES[name]
