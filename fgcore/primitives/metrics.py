"""How good and how consistent are the primitives: accuracy, centre error, keypoint correspondence.

Correspondence score (uses the procedural generator's known keypoints, never seen in training):
for keypoint k on instances A and B (A != B), take the primitive j whose centre on A is nearest
k_A, and measure on B

- ``centre``: ||c_B[j] - k_B||, how far B's primitive j lies from B's keypoint;
- ``transfer``: ||k_A + (c_B[j] - c_A[j]) - k_B||, the keypoint moved by the primitive offset
  (exactly how ``transfer`` moves a grasp by Delta s);

against baselines that use no primitives:

- ``nn``: the raw canonical-coordinate nearest neighbour, B's surface point nearest to k_A;
- ``identity``: k_A itself (the same canonical coordinates on B).

Each in metres and divided by B's bbox diagonal, averaged over all (pair, keypoint) cases.
Cases where j has no centre on B count in ``missing`` and are left out of the means.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np


def nearest_present(centres: np.ndarray, point: np.ndarray) -> int:
    """Index of the finite row of (S, 3) ``centres`` nearest ``point`` (-1 if none is finite)."""
    ok = np.isfinite(centres).all(1)
    if not ok.any():
        return -1
    d = np.where(ok, np.linalg.norm(np.where(ok[:, None], centres, 0.0) - point, axis=1), np.inf)
    return int(np.argmin(d))


def correspondence_score(
    centres: Mapping[str, np.ndarray],
    keypoints: Mapping[str, Mapping[str, np.ndarray]],
    surfaces: Mapping[str, np.ndarray],
    scales: Mapping[str, float],
) -> dict:
    """Keypoint correspondence through primitives vs. canonical-coordinate baselines.

    Parameters
    ----------
    centres : object_id -> (S, 3) primitive centres (metric canonical, NaN = missing).
    keypoints : object_id -> {name: (3,)} canonical keypoints.
    surfaces : object_id -> (M, 3) surface points (for the nearest-neighbour baseline).
    scales : object_id -> bbox diagonal (m).

    Returns
    -------
    dict with ``pairs``, ``cases``, ``missing`` (share), ``{centre,transfer,nn,identity}_m`` and
    ``..._norm`` means, and ``per_keypoint`` {name: {centre_m, transfer_m, nn_m, identity_m}}.
    """
    ids = [i for i in centres if i in keypoints and keypoints[i]]
    errs: dict[str, list[float]] = {k: [] for k in ("centre", "transfer", "nn", "identity")}
    norm: dict[str, list[float]] = {k: [] for k in errs}
    per_kp: dict[str, dict[str, list[float]]] = {}
    cases = missing = pairs = 0
    for a in ids:
        for b in ids:
            if a == b:
                continue
            pairs += 1
            for name, ka in keypoints[a].items():
                kb = keypoints[b].get(name)
                if kb is None:
                    continue
                cases += 1
                j = nearest_present(centres[a], ka)
                if j < 0 or not np.isfinite(centres[b][j]).all():
                    missing += 1
                    continue
                nn = surfaces[b][np.argmin(np.linalg.norm(surfaces[b] - ka, axis=1))]
                vals = {
                    "centre": np.linalg.norm(centres[b][j] - kb),
                    "transfer": np.linalg.norm(ka + centres[b][j] - centres[a][j] - kb),
                    "nn": np.linalg.norm(nn - kb),
                    "identity": np.linalg.norm(ka - kb),
                }
                slot = per_kp.setdefault(name, {k: [] for k in errs})
                for k, v in vals.items():
                    errs[k].append(float(v))
                    norm[k].append(float(v) / scales[b])
                    slot[k].append(float(v))
    out: dict = {"pairs": pairs, "cases": cases, "missing": missing / cases if cases else float("nan")}
    for k in errs:
        out[f"{k}_m"] = float(np.mean(errs[k])) if errs[k] else float("nan")
        out[f"{k}_norm"] = float(np.mean(norm[k])) if norm[k] else float("nan")
    out["per_keypoint"] = {
        name: {f"{k}_m": float(np.mean(v)) if v else float("nan") for k, v in d.items()} for name, d in sorted(per_kp.items())
    }
    return out


def centre_error(pred: np.ndarray, ref: np.ndarray) -> dict:
    """Compare (S, 3) predicted centres with (S, 3) reference centres (NaN = missing).

    Returns
    -------
    dict: ``error_m`` mean distance over labels present in both, ``missing`` share of reference
    labels the prediction lacks, ``spurious`` share of predicted labels the reference lacks,
    ``n_ref`` / ``n_pred`` present counts.
    """
    p = np.isfinite(pred).all(1)
    r = np.isfinite(ref).all(1)
    both = p & r
    return {
        "error_m": float(np.linalg.norm(pred[both] - ref[both], axis=1).mean()) if both.any() else float("nan"),
        "missing": float((r & ~p).sum() / r.sum()) if r.any() else float("nan"),
        "spurious": float((p & ~r).sum() / p.sum()) if p.any() else float("nan"),
        "n_ref": int(r.sum()),
        "n_pred": int(p.sum()),
    }
