"""Convex decompositions of object meshes for pybullet, cached on disk by mesh hash.

Moving bodies in Bullet collide as convex shapes, so a mug or bowl must be a set of convex parts
(CoACD, Wei et al. 2022; or pybullet's V-HACD, Mamou et al. 2016, the faster, coarser ``vhacd``
effort), never one hull (that would fill the cavity). A mesh that already is
convex (its volume within 0.5 % of its hull's) is used as its own hull. The parts are written as
one OBJ with one ``o`` group per part, which pybullet loads as a compound of convex hulls.
Cache: ``<cache_dir>/decomp/<sha256 of vertices, faces and settings>.obj``.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from fgcore.artifacts import atomic_path
from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy
from fgcore.sim.config import DECOMPOSITION_EFFORTS
from fgcore.sim.hand import cache_dir

log = logging.getLogger(__name__)

coacd = lazy("coacd")
o3d = lazy("open3d")
pybullet = lazy("pybullet")


def mesh_hash(vertices: np.ndarray, faces: np.ndarray, *settings: object) -> str:
    """sha256 hex of float64 vertices (N, 3), int64 faces (M, 3) and the settings."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    h.update(repr(settings).encode())
    return h.hexdigest()


COACD_SETTINGS = dict(mcts_iterations=60, mcts_nodes=10, resolution=1000)
"""CoACD search settings (lighter than its defaults: ~1 min for a 2k-face mug instead of ~2)."""

VHACD_SETTINGS = dict(resolution=100_000, depth=6, concavity=0.001, maxNumVerticesPerCH=32)
"""pybullet V-HACD settings of the ``vhacd`` effort: 100k voxels (about 2 mm on a mug), up to 6
clipping stages (<= 64 parts), concavity 0.001, <= 32 vertices a part."""

EFFORTS = {"standard": ("coacd", COACD_SETTINGS),
           "fast": ("coacd", dict(mcts_iterations=30, mcts_nodes=10, resolution=500, mcts_max_depth=2)),
           "vhacd": ("vhacd", VHACD_SETTINGS)}
"""Decomposition engine and its settings by ``SimConfig.decomposition_effort``. ``fast`` halves
CoACD's search (a completed 20k-face mug at 0.2 / 8 parts: 10.2 -> 4.6 s on 2 cores, a one-off
probe of 17 Dec 2026), for the filter's meshes, which are new every target (docs/sim.md).
``vhacd`` is pybullet's voxel-based V-HACD (one core, threshold and max_hulls unused, no decimation:
it voxelises the mesh): on the default profile's completed mugs 1.0 s a mesh against the fast
CoACD's 3.9 s (max 1.3 against 14.8 s), its verdicts a little further from a fine decomposition's
(``benchmarks.filter_decomposition``, docs/sim.md)."""
assert tuple(EFFORTS) == DECOMPOSITION_EFFORTS


def decimated(mesh, max_faces: int):
    """``mesh`` reduced to at most ``max_faces`` faces by quadric decimation (open3d; object frame,
    m), or to twice that when the first result intersects itself, or ``mesh`` itself when neither
    is clean (edge- and vertex-manifold, closed, not self-intersecting: open3d's ``is_watertight``),
    when it has no more faces than that, or when ``max_faces`` is 0. Only a clean result may skip
    CoACD's manifold pre-processing (a self-intersecting one can crash CoACD without it; of the
    default profile's 24 mug and bowl completed meshes, 6 are not clean at 4,000 faces, 3 at 8,000). Deterministic;
    at 4,000 faces a completed mug or bowl moved its surface by at most 0.5-0.7 mm (6 meshes, a one-off
    probe of 17 Dec 2026)."""
    if max_faces <= 0 or len(mesh.faces) <= max_faces:
        return mesh

    o3d_mesh = as_open3d(mesh)
    for n in (max_faces, 2 * max_faces):
        if n >= len(mesh.faces):
            break
        small = o3d_mesh.simplify_quadric_decimation(int(n))
        if small.is_watertight():
            return trimesh.Trimesh(np.asarray(small.vertices), np.asarray(small.triangles), process=True)
    return mesh


def as_open3d(mesh):
    """A trimesh (V, 3) vertices, (F, 3) faces -> an open3d TriangleMesh of them (float64, int32)."""
    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(mesh.vertices, dtype=np.float64)),
                                     o3d.utility.Vector3iVector(np.asarray(mesh.faces, dtype=np.int32)))


def is_clean(mesh) -> bool:
    """Whether a trimesh is what ``decimated`` accepts: edge- and vertex-manifold, closed and not
    self-intersecting (open3d's ``is_watertight``). CoACD may skip its manifold pre-processing on
    such a mesh; on another it voxel-remeshes it first, which on a completed mug took 10-12 s of a
    decomposition that takes 1-3 s on a clean mesh (docs/sim.md)."""
    return bool(as_open3d(mesh).is_watertight())


def convex_parts(mesh, threshold: float = 0.05, max_hulls: int = 32, seed: int = 0, *, engine: str = "coacd",
                 **settings) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convex parts [(vertices (V, 3), faces (F, 3)), ...] of a trimesh mesh (object frame, m).

    An open mesh is first repaired (``trimesh.repair.fill_holes`` on a copy); if it stays open,
    CoACD's manifold pre-processing closes it (slower). ``engine``: ``coacd`` (``settings``
    override ``COACD_SETTINGS``) or ``vhacd`` (``vhacd_parts`` with ``settings``; threshold, max_hulls
    and seed unused). Raises a one-line ``FuncGraspError`` on an empty or degenerate mesh.
    """
    if mesh is None or len(mesh.faces) == 0 or len(mesh.vertices) < 4:
        raise FuncGraspError("object mesh: empty or fewer than 4 vertices, cannot decompose")
    if not np.isfinite(mesh.vertices).all():
        raise FuncGraspError("object mesh: non-finite vertices")
    if not mesh.is_watertight:
        mesh = mesh.copy()
        trimesh.repair.fill_holes(mesh)
        log.info("object mesh is open; after filling holes watertight=%s", mesh.is_watertight)
    try:
        hull = mesh.convex_hull
    except Exception:
        raise FuncGraspError("object mesh: degenerate (flat or collinear), cannot build a convex hull") from None
    if mesh.is_watertight and hull.volume > 0 and abs(mesh.volume) >= 0.995 * hull.volume:
        return [(np.asarray(hull.vertices), np.asarray(hull.faces))]

    if engine == "vhacd":
        parts = vhacd_parts(mesh, **settings)
    else:
        coacd.set_log_level("error")
        parts = coacd.run_coacd(
            coacd.Mesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int32)),
            threshold=threshold, max_convex_hull=max_hulls, seed=seed, **{**COACD_SETTINGS, **settings},
        )
    out = []
    for v, f in parts:
        part = trimesh.Trimesh(np.asarray(v), np.asarray(f), process=True)
        if len(part.vertices) >= 4 and part.volume > 1e-12:
            out.append((np.asarray(part.vertices), np.asarray(part.faces)))
    if not out:
        raise FuncGraspError("object mesh: convex decomposition produced no parts")
    return out


@contextlib.contextmanager
def _stdout_to_devnull():
    """File descriptor 1 goes to /dev/null inside the block (V-HACD prints its progress from C)."""
    sys.stdout.flush()
    saved, devnull = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def vhacd_parts(mesh, **settings) -> list[tuple[np.ndarray, np.ndarray]]:
    """pybullet's V-HACD of a trimesh mesh (object frame, m) -> [(vertices (V, 3), faces (F, 3)), ...]
    convex hulls, in V-HACD's order (``settings``: ``pybullet.vhacd`` keywords, e.g.
    ``VHACD_SETTINGS``). Deterministic (no random search, one thread); works through OBJ files in a
    temporary folder, V-HACD's console output silenced."""
    with tempfile.TemporaryDirectory(prefix="fg_vhacd_") as tmp:
        src, out, log_file = (os.path.join(tmp, n) for n in ("in.obj", "out.obj", "log.txt"))
        mesh.export(src, file_type="obj")
        with _stdout_to_devnull():
            pybullet.vhacd(src, out, log_file, **settings)
        if not os.path.isfile(out):
            raise FuncGraspError("object mesh: V-HACD wrote no decomposition")
        return load_parts(out)  # V-HACD writes one ``o`` group of hull vertices and faces per part, as we do


def digest_path(path: str | Path) -> Path:
    """The sidecar holding the sha256 of a cached decomposition OBJ (``<key>.obj.sha256``)."""
    return Path(f"{path}.sha256")


def write_parts_obj(parts: list[tuple[np.ndarray, np.ndarray]], path: Path) -> None:
    """Write convex parts as one OBJ, one ``o part_k`` group each, and its content hash beside it
    (``digest_path``), both atomically."""
    lines, offset = [], 1
    for k, (v, f) in enumerate(parts):
        lines.append(f"o part_{k}")
        lines.extend(f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in v)
        lines.extend(f"f {a + offset} {b + offset} {c + offset}" for a, b, c in f)
        offset += len(v)
    write_with_digest(path, ("\n".join(lines) + "\n").encode())


def write_with_digest(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` and its sha256 to the sidecar (``digest_path``), both atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    with atomic_path(digest_path(path)) as tmp:
        tmp.write_text(hashlib.sha256(data).hexdigest() + "\n")


_CHECKED: dict[tuple[str, int, int], bool] = {}
"""``valid_parts_file`` verdicts of this process by (path, mtime_ns, size): each run_trials call
looks its decomposition up again, and parsing a 10k-line OBJ every time is wasted I/O."""


def _digest_ok(path: Path) -> bool:
    """The file's sha256 equals its sidecar's (an entry of an older version without one: True)."""
    side = digest_path(path)
    if not side.is_file():
        return True
    try:
        return side.read_text().strip() == hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return False


def valid_parts_file(path: str | Path) -> bool:
    """True if ``path`` matches its content hash (``digest_path``, written with it) and reads as a
    decomposition OBJ: at least one part, every part with >= 4 finite vertices and >= 4 faces
    indexing them. A garbled cache entry made pybullet segfault; a truncated or edited one that
    still parses fails the hash."""
    try:
        st = Path(path).stat()
    except OSError:
        return False
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key not in _CHECKED:
        try:
            parts = load_parts(path) if _digest_ok(Path(path)) else []
        except (OSError, ValueError, IndexError, UnicodeDecodeError):
            parts = []
        _CHECKED[key] = bool(parts) and all(
            len(v) >= 4 and np.isfinite(v).all() and len(f) >= 4 and f.min() >= 0 and f.max() < len(v) for v, f in parts)
    return _CHECKED[key]


def decomposition_path(mesh, threshold: float = 0.05, max_hulls: int = 32, seed: int = 0, *, faces: int = 0,
                       effort: str = "standard") -> Path:
    """Where ``decomposition`` caches ``mesh``'s parts at these settings (nothing is computed)."""
    if effort not in EFFORTS:
        raise FuncGraspError(f"decomposition effort: expected one of {sorted(EFFORTS)}, got {effort!r}")
    engine, settings = EFFORTS[effort]
    extra = () if (faces, effort) == (0, "standard") else (faces, effort)
    if engine == "vhacd":
        extra += tuple(sorted(settings.items()))
    key = mesh_hash(mesh.vertices, mesh.faces, "coacd-v1", threshold, max_hulls, seed, *extra)
    return cache_dir() / "decomp" / f"{key}.obj"


def decomposition(mesh, threshold: float = 0.05, max_hulls: int = 32, seed: int = 0, *, faces: int = 0,
                  effort: str = "standard") -> Path:
    """Path of the cached decomposition OBJ of ``mesh`` (computing it on a miss or when the cached
    file does not read as a decomposition, ``valid_parts_file``). ``faces`` > 0: CoACD runs on the
    mesh decimated to that many faces when that gives a clean mesh (``decimated``; then without
    CoACD's manifold pre-processing), else on the mesh as it is (V-HACD always on the mesh as it
    is); ``effort``: a key of ``EFFORTS``. Both are part of the cache key unless at their defaults
    (so earlier caches stay valid), V-HACD's settings too."""
    path = decomposition_path(mesh, threshold, max_hulls, seed, faces=faces, effort=effort)
    engine, settings = EFFORTS[effort]
    cached = path.is_file()
    if cached and not valid_parts_file(path):
        log.warning("%s: corrupt cached decomposition, rebuilding it", path)
        cached = False
    if not cached:
        log.info("convex decomposition (%s) of a %d-face mesh (cached at %s)", engine, len(mesh.faces), path)
        small = decimated(mesh, faces) if engine == "coacd" else mesh
        if small is not mesh:
            settings = dict(settings, preprocess_mode="off")  # a clean decimation
        write_parts_obj(convex_parts(small, threshold, max_hulls, seed, engine=engine, **settings), path)
    return path


def carry(path: str | Path, dest_dir: str | Path) -> Path:
    """Copy the cached decomposition at ``path`` (a ``decomposition`` result) with its content hash
    into ``dest_dir`` under its cache name, so that an artifact folder carries it to another
    machine (``seed_cache``) -> the copy's path."""
    path, dest = Path(path), Path(dest_dir) / Path(path).name
    if not valid_parts_file(path):
        raise FuncGraspError(f"{path}: not a valid cached decomposition, nothing to carry")
    write_with_digest(dest, path.read_bytes())
    return dest


def seed_cache(src_dir: str | Path) -> int:
    """Copy the decompositions an artifact folder carries (``carry``) into this machine's cache
    where they are missing or invalid -> how many were copied (a missing folder: 0).

    Their names are the cache keys (the hash of mesh, settings and seed, ``decomposition``), so a
    carried file is only ever found for the mesh and settings it was made for, and the cache holds
    the bytes CoACD would have written. A carried file that fails its content hash is skipped with
    a warning (the decomposition is then computed where it is needed, as without it).
    """
    src_dir = Path(src_dir)
    if not src_dir.is_dir():
        return 0
    copied = 0
    for src in sorted(src_dir.glob("*.obj")):
        dest = cache_dir() / "decomp" / src.name
        if dest.is_file() and valid_parts_file(dest):
            continue
        if not valid_parts_file(src):
            log.warning("%s: carried decomposition does not match its content hash; not used", src)
            continue
        write_with_digest(dest, src.read_bytes())
        copied += 1
    return copied


def content_path(sha256: str) -> Path:
    """Where a decomposition shipped by content lives in this machine's cache:
    ``<cache_dir>/content/<sha256>.obj`` (``materialise``)."""
    return cache_dir() / "content" / f"{sha256}.obj"


def materialise(sha256: str, fetch) -> Path:
    """Path of the decomposition OBJ whose bytes hash to ``sha256`` in this machine's cache.

    A remote trial worker gets an object by content, not by a path on the driver's disk: if
    ``content_path(sha256)`` holds those bytes (its sidecar says so and they hash to it) it is
    reused without calling ``fetch``; otherwise ``fetch()`` -> bytes is called, checked against
    ``sha256`` and written atomically with its sidecar, so concurrent workers on one machine
    never see a partial file.
    """
    path = content_path(sha256)
    side = digest_path(path)
    if path.is_file() and side.is_file() and _digest_ok(path):
        return path
    data = bytes(fetch())
    got = hashlib.sha256(data).hexdigest()
    if got != sha256:
        raise FuncGraspError(f"decomposition {sha256[:12]}: shipped bytes hash to {got[:12]}, not to their name")
    write_with_digest(path, data)  # its sidecar holds got == sha256
    return path


def load_parts(path: str | Path) -> list[tuple[np.ndarray, np.ndarray]]:
    """Read the convex parts [(vertices (V, 3), faces (F, 3)), ...] of a decomposition OBJ."""
    parts, verts, faces, offset = [], [], [], 1
    for line in Path(path).read_text().splitlines():
        if line.startswith("o ") and verts:
            parts.append((np.array(verts), np.array(faces) - offset))
            offset += len(verts)
            verts, faces = [], []
        elif line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            faces.append([int(x.split("/")[0]) for x in line.split()[1:4]])
    if verts:
        parts.append((np.array(verts), np.array(faces) - offset))
    return parts


def simplify_hull(vertices: np.ndarray, tolerance: float) -> np.ndarray:
    """A subset (K, 3) of a convex part's vertices (V, 3) whose hull lies within ``tolerance`` (m)
    of the part's hull.

    Greedy: start from the 6 axis-extreme hull vertices and add the vertex farthest outside the
    current hull (largest facet-plane violation) until none is farther than ``tolerance``. The
    subset's hull is inside the original, so a part never grows. CoACD hulls of curved walls have
    hundreds of vertices (a mug: 5,779 over 28 parts) and every GJK support query in Bullet walks
    all of them; at 0.5 mm most parts keep a few dozen.
    """
    v = np.asarray(vertices, dtype=np.float64)
    try:
        v = v[ConvexHull(v).vertices]
    except QhullError:
        return v
    sel = sorted({int(i) for i in np.concatenate([np.argmin(v, 0), np.argmax(v, 0)])})
    while len(sel) < len(v):
        try:
            eq = ConvexHull(v[sel]).equations  # (F, 4): n . x + b <= 0 inside
        except QhullError:  # flat start: add the farthest vertex from the current set
            far = np.linalg.norm(v[:, None] - v[sel][None], axis=2).min(1)
            sel.append(int(np.argmax(far)))
            continue
        out = (v @ eq[:, :3].T + eq[:, 3]).max(1)
        out[sel] = -np.inf
        i = int(np.argmax(out))
        if out[i] <= tolerance:
            break
        sel.append(i)
    return v[sel]


def simplified(path: str | Path, tolerance: float) -> Path:
    """Path of the decomposition OBJ at ``path`` with every part simplified (``simplify_hull``),
    cached beside it by content hash and tolerance; ``tolerance`` 0 returns ``path``."""
    if tolerance <= 0:
        return Path(path)
    path = Path(path)
    key = hashlib.sha256(path.read_bytes() + repr(("simplify-v1", float(tolerance))).encode()).hexdigest()
    out = path.parent / f"{key}.obj"
    if not out.is_file() or not valid_parts_file(out):
        parts = []
        for v, _ in load_parts(path):
            hull = trimesh.Trimesh(simplify_hull(v, tolerance)).convex_hull
            parts.append((np.asarray(hull.vertices), np.asarray(hull.faces)))
        write_parts_obj(parts, out)
    return out
