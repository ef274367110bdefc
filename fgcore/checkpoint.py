"""The one model-file format: a ``.pt`` dict of tensors and plain data, read without unpickling code.

Every network of the pipeline (pose, completion, sphere decoder, segmentation, NSGF) is written
by ``save_checkpoint`` and read by ``load_checkpoint``: ``torch.load(weights_only=True)`` refuses
any pickled object other than tensors, containers and numbers, so a model file from a bundle a
user downloaded cannot run code. Each kind keeps its own keys (listed where it is saved); a file
that is missing, unreadable, refused, of another kind or lacking a key is a one-line
``ArtifactError`` that names the file and the ``dvc repro`` target that rebuilds it.
"""

from __future__ import annotations

import io
import pickle
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from fgcore.artifacts import atomic_path
from fgcore.errors import ArtifactError
from fgcore.lazy import lazy, loaded

torch = lazy("torch")


def save_checkpoint(path: str | Path, blob: dict[str, Any]) -> None:
    """Write ``blob`` (tensors, dicts, lists, str, numbers) as ``path`` atomically.

    Saved through a buffer, not the temporary file: torch names the archive's root folder after
    its file, so the bytes would differ run to run.
    """
    buf = io.BytesIO()
    torch.save(blob, buf)
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.getvalue())


def _article(word: str) -> str:
    return "an" if word[:1].lower() in "aeiou" or word.startswith("NSGF") else "a"


def load_checkpoint(path: str | Path, what: str, made_by: str, required: Sequence[str] = (),
                    accept: Callable[[dict], bool] | None = None) -> dict[str, Any]:
    """The dict in the model file ``path`` (a ``what``, rebuilt by ``made_by``), loaded safely.

    required : keys the dict must have; accept : a test of the dict (e.g. its format tag).
    """
    loaded(torch)  # here, before the try below: a missing torch is an ImportError, not "not a readable file"
    path = Path(path)
    again = f"rebuild it with `{made_by}`"
    if not path.is_file():
        raise ArtifactError(f"{path}: {what} not found; {again}")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        if "global" in str(exc).lower():  # torch refused a pickled callable it does not allow
            raise ArtifactError(f"{path}: refused: the {what} file holds pickled Python objects "
                                f"(not only tensors and plain data) and could run code; {again}") from None
        raise ArtifactError(f"{path}: not a readable {what} file (UnpicklingError); {again}") from None
    except Exception as exc:  # torch raises many types for corrupt files
        raise ArtifactError(f"{path}: not a readable {what} file ({type(exc).__name__}); {again}") from None
    if not isinstance(blob, dict) or (accept is not None and not accept(blob)):
        raise ArtifactError(f"{path}: not {_article(what)} {what} file; {again}")
    missing = [k for k in required if k not in blob]
    if missing:
        raise ArtifactError(f"{path}: incomplete {what} file (no {missing[0]!r}); {again}")
    return blob


def restore(model, state_dict: Any, path: str | Path, what: str, made_by: str):
    """``model`` with ``state_dict`` loaded (its train/eval mode unchanged); a mismatch is a one-line
    ``ArtifactError``."""
    try:
        model.load_state_dict(state_dict)
    except (RuntimeError, KeyError, TypeError, AttributeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ArtifactError(f"{path}: {what} weights do not match its config ({first[:120]}); "
                            f"rebuild it with `{made_by}`") from None
    return model
