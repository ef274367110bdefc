"""A small DGCNN-style part-segmentation network: surface points -> logits over N_S primitive labels.

Stands in for the paper's modified 3D-GCN. Input: (B, N, 3) surface points in the cloud's own
normalised frame (``normalise_cloud``: bbox centre at 0, unit bbox diagonal), so a completed
mesh in the metric canonical frame and a training mesh are treated alike. Architecture:

    knn graph (k, on xyz, computed once) -> EdgeConv(3 -> w) -> EdgeConv(w -> w)
    -> pointwise MLP to 4w -> global max pool -> per-point head on [xyz, e1, e2, global]
    (4w -> 2w -> N_S)

EdgeConv uses the factorisation W [f_i, f_j - f_i] = (W_a - W_b) f_i + W_b f_j, so the matmuls
are per point and only a gather + max runs per edge (cheap on a CPU).
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import nn
from tqdm import tqdm

from fgcore.checkpoint import load_checkpoint, restore, save_checkpoint
from fgcore.errors import FuncGraspError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SegNetSpec:
    """What a saved network was built from (kept in model.pt)."""

    n_labels: int = 256
    width: int = 64
    k: int = 16
    n_points: int = 2048
    bandwidth: float = 0.06
    """Mean Shift bandwidth used by ``infer.primitive_centres`` (normalised)."""


def normalise_cloud(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(N, 3) points -> (normalised (N, 3) float32, bbox centre (3,), bbox diagonal s)."""
    p = np.asarray(points, dtype=np.float64)
    lo, hi = p.min(0), p.max(0)
    centre = (lo + hi) / 2
    scale = float(np.linalg.norm(hi - lo))
    if not scale > 0:
        raise FuncGraspError("points: the cloud has zero extent")
    return ((p - centre) / scale).astype(np.float32), centre, scale


def knn(x: torch.Tensor, k: int) -> torch.Tensor:
    """(B, N, 3) -> (B, N, k) int64 indices of each point's k nearest points (itself included).

    A k-d tree per cloud (scipy): the graph needs no gradient, and a dense N x N distance matrix
    with ``topk`` costs ~100x more on a CPU. The queries run on every core (``workers=-1``: each
    point's answer is computed alone, so the indices are the same with any number of threads;
    ~17 % of a training step ran here on one core).
    """
    pts = x.detach().cpu().numpy()
    idx = np.stack([cKDTree(p).query(p, k=k, workers=-1)[1].reshape(len(p), k) for p in pts])
    return torch.from_numpy(idx.astype(np.int64))


def gather_neighbours(f: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """(B, N, C) features, (B, N, k) indices -> (B, N, k, C) neighbour features."""
    b, n, k = idx.shape
    flat = idx.reshape(b, n * k, 1).expand(-1, -1, f.shape[-1])
    return torch.gather(f, 1, flat).view(b, n, k, f.shape[-1])


class EdgeConv(nn.Module):
    """max_j LeakyReLU(W [f_i, f_j - f_i] + b) over the k neighbours j of i."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.centre = nn.Linear(c_in, c_out)
        self.neigh = nn.Linear(c_in, c_out, bias=False)
        self.norm = nn.LayerNorm(c_out)

    def forward(self, f: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        a = self.centre(f) - self.neigh(f)  # (W_a - W_b) f_i + b
        e = a[:, :, None, :] + gather_neighbours(self.neigh(f), idx)  # + W_b f_j
        return nn.functional.leaky_relu(self.norm(e.max(dim=2).values), 0.2)


class SegNet(nn.Module):
    """(B, N, 3) normalised points -> (B, N, n_labels) logits."""

    def __init__(self, spec: SegNetSpec) -> None:
        super().__init__()
        self.spec = spec
        w = spec.width
        self.e1 = EdgeConv(3, w)
        self.e2 = EdgeConv(w, w)
        self.point = nn.Sequential(nn.Linear(3 + 2 * w, 4 * w), nn.LeakyReLU(0.2))
        self.head_local = nn.Linear(3 + 2 * w, 4 * w)
        self.head_global = nn.Linear(4 * w, 4 * w, bias=False)
        self.head = nn.Sequential(
            nn.LeakyReLU(0.2),
            nn.Linear(4 * w, 2 * w),
            nn.LeakyReLU(0.2),
            nn.Linear(2 * w, spec.n_labels),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        idx = knn(x, min(self.spec.k, x.shape[1]))
        f1 = self.e1(x, idx)
        f2 = self.e2(f1, idx)
        local = torch.cat([x, f1, f2], dim=-1)
        glob = self.point(local).max(dim=1).values  # (B, 4w)
        # Linear on [local, global] without materialising the broadcast concat.
        return self.head(self.head_local(local) + self.head_global(glob)[:, None, :])


def build_segnet(spec: SegNetSpec, seed: int) -> SegNet:
    """A network with weights from a scoped torch seed (no global RNG state is changed)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return SegNet(spec)


@dataclass(frozen=True)
class LabelledCloud:
    """One shape's labelled surface points (the fit_primitives labels)."""

    object_id: str
    points: np.ndarray
    """(M, 3) float32 surface points, metric canonical frame."""
    labels: np.ndarray
    """(M,) int64 primitive labels."""


def sample_batch(
    clouds: Sequence[LabelledCloud], n_points: int, noise: float, rng: np.random.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Resample ``n_points`` of each cloud (without replacement when it can), normalise, jitter.

    Returns (B, n_points, 3) float32 inputs and (B, n_points) int64 labels.
    """
    xs, ys = [], []
    for c in clouds:
        pick = rng.choice(len(c.points), n_points, replace=len(c.points) < n_points)
        x, _, _ = normalise_cloud(c.points[pick])
        if noise > 0:
            x = x + rng.normal(scale=noise, size=x.shape).astype(np.float32)
        xs.append(x)
        ys.append(c.labels[pick])
    return torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(ys).astype(np.int64))


@torch.no_grad()
def predict_labels(model: SegNet, points: np.ndarray, seed: int = 0) -> np.ndarray:
    """Labels (N,) for (N, 3) points in any frame (normalised inside).

    Clouds larger than ``spec.n_points`` are split into random chunks of about n_points (a seeded
    permutation), each a uniform subsample run through the net, so every point gets a label.
    """
    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    x, _, _ = normalise_cloud(pts)
    model.eval()
    if n <= model.spec.n_points:
        return model(torch.from_numpy(x[None]))[0].argmax(-1).numpy()
    perm = np.random.default_rng(seed).permutation(n)
    chunks = np.array_split(perm, int(np.ceil(n / model.spec.n_points)))
    labels = np.empty(n, dtype=np.int64)
    for ch in chunks:
        labels[ch] = model(torch.from_numpy(x[ch][None]))[0].argmax(-1).numpy()
    return labels


@torch.no_grad()
def accuracy(model: SegNet, clouds: Sequence[LabelledCloud], n_points: int, seed: int) -> float:
    """Mean per-point label accuracy over clouds, each a seeded ``n_points`` subsample (no noise)."""
    if not clouds:
        return float("nan")
    rng = np.random.default_rng(seed)
    model.eval()
    accs = []
    for c in clouds:
        x, y = sample_batch([c], n_points, 0.0, rng)
        accs.append(float((model(x).argmax(-1) == y).float().mean()))
    return float(np.mean(accs))


def train_segnet(
    train: Sequence[LabelledCloud],
    spec: SegNetSpec,
    iterations: int,
    batch_size: int,
    lr: float,
    noise: float,
    seed: int,
    callback: Callable[[int, float, SegNet], None] | None = None,
) -> tuple[SegNet, list[float]]:
    """Train with Adam and cross-entropy on resampled, jittered clouds.

    ``callback(step, loss, model)`` runs after every step (logging, evaluation). Returns the model
    (in eval mode) and the per-step loss history.
    """
    if not train:
        raise FuncGraspError("train_segmentation: no labelled training shapes")
    rng = np.random.default_rng(seed)
    model = build_segnet(spec, int(rng.integers(2**31)))
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    history = []
    for step in tqdm(range(iterations), desc="train segnet", leave=False, mininterval=2.0):
        model.train()
        sel = rng.choice(len(train), batch_size, replace=len(train) < batch_size)
        x, y = sample_batch([train[i] for i in np.sort(sel)], spec.n_points, noise, rng)
        loss = nn.functional.cross_entropy(model(x).reshape(-1, spec.n_labels), y.reshape(-1))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        history.append(float(loss.detach()))
        if callback is not None:
            callback(step, history[-1], model)
    model.eval()
    return model, history


def save_segnet(path: str | Path, model: SegNet, extra: dict | None = None) -> None:
    """Write the state dict with its spec (and ``extra`` config) atomically."""
    save_checkpoint(path, {"state_dict": model.state_dict(), "spec": asdict(model.spec), "config": dict(extra or {})})


def load_segnet(path: str | Path) -> SegNet:
    """Read a network written by ``save_segnet`` (eval mode); a bad file is a one-line error."""
    made_by = "dvc repro train_segmentation"
    blob = load_checkpoint(path, "segmentation model", made_by, ("state_dict", "spec"))
    try:
        model = SegNet(SegNetSpec(**blob["spec"]))
    except (TypeError, ValueError) as exc:
        raise FuncGraspError(f"{path}: segmentation model has a bad 'spec' ({exc}); rebuild it with `{made_by}`") from None
    return restore(model, blob["state_dict"], path, "segmentation model", made_by).eval()
