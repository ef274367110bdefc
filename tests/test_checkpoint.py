"""The one model-file format: safe loading, one-line errors naming the file and the rebuild."""

from __future__ import annotations

import os
import pickle

import pytest
import torch

from fgcore.checkpoint import load_checkpoint, restore, save_checkpoint
from fgcore.errors import ArtifactError


class _Boom:
    """Unpickling this runs ``os.system``: what a hostile model file would carry."""

    def __reduce__(self):
        return (os.system, ("touch PWNED",))


def test_round_trip_is_byte_stable(tmp_path):
    blob = {"kind": "x", "arch": {"width": 4}, "state_dict": {"w": torch.arange(6.0)}, "ids": ["a", "b"], "t": (1, 2.0)}
    save_checkpoint(tmp_path / "a.pt", blob)
    save_checkpoint(tmp_path / "b.pt", blob)
    assert (tmp_path / "a.pt").read_bytes() == (tmp_path / "b.pt").read_bytes()
    back = load_checkpoint(tmp_path / "a.pt", "x model", "dvc repro x", ("arch", "state_dict"))
    assert torch.equal(back["state_dict"]["w"], blob["state_dict"]["w"]) and back["t"] == (1, 2.0)


def test_a_pickle_that_runs_code_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    evil = tmp_path / "model.pt"
    torch.save({"kind": "pose", "state_dict": {}, "payload": _Boom()}, evil)  # a plain pickle inside the torch zip
    with pytest.raises(ArtifactError, match=r"model.pt: refused: .*could run code; rebuild it with `dvc repro train_pose`"):
        load_checkpoint(evil, "pose model", "dvc repro train_pose")
    raw = tmp_path / "raw.pt"
    raw.write_bytes(pickle.dumps(_Boom()))  # a legacy (non-zip) pickle
    with pytest.raises(ArtifactError, match="raw.pt: "):
        load_checkpoint(raw, "pose model", "dvc repro train_pose")
    assert not (tmp_path / "PWNED").exists()


def test_every_network_loader_refuses_the_hostile_file(tmp_path, monkeypatch):
    from fgcore.geometry.train import load_completion_model, load_pose_model
    from fgcore.nsgf.model import load_nsgf
    from fgcore.primitives.model import load_decoder
    from fgcore.primitives.segnet import load_segnet

    monkeypatch.chdir(tmp_path)
    evil = tmp_path / "model.pt"
    torch.save({"kind": "pose", "format": "x", "payload": _Boom()}, evil)
    for load in (load_pose_model, load_completion_model, load_nsgf, load_decoder, load_segnet):
        with pytest.raises(ArtifactError, match="refused"):
            load(evil)
    assert not (tmp_path / "PWNED").exists()


@pytest.mark.parametrize(
    "blob, match",
    [
        ({"kind": "completion", "arch": {}, "config": {}, "state_dict": {}}, r"not a pose model file; rebuild it with `dvc repro train_pose`"),
        ({"kind": "pose", "config": {}, "state_dict": {}}, r"incomplete pose model file \(no 'arch'\)"),
        ({"kind": "pose", "arch": {"nope": 1}, "config": {}, "state_dict": {}}, r"bad 'arch'"),
        ({"kind": "pose", "arch": {}, "config": {}, "state_dict": {"x": torch.zeros(1)}}, r"weights do not match its config"),
        ([1, 2], r"not a pose model file"),
    ],
)
def test_incomplete_model_files_name_the_file_and_the_rebuild(tmp_path, blob, match):
    from fgcore.geometry.train import load_pose_model

    save_checkpoint(tmp_path / "model.pt", blob)
    with pytest.raises(ArtifactError, match=match) as exc:
        load_pose_model(tmp_path / "model.pt")
    assert str(exc.value).startswith(str(tmp_path / "model.pt")) and "\n" not in str(exc.value)


def test_missing_and_garbled_files(tmp_path):
    with pytest.raises(ArtifactError, match=r"nope.pt: NSGF not found; rebuild it with `dvc repro fit_source`"):
        from fgcore.nsgf.model import load_nsgf

        load_nsgf(tmp_path / "nope.pt")
    (tmp_path / "junk.pt").write_bytes(b"\x00garbage" * 10)
    with pytest.raises(ArtifactError, match=r"junk.pt: not a readable segmentation model file"):
        from fgcore.primitives.segnet import load_segnet

        load_segnet(tmp_path / "junk.pt")


def test_restore_reports_a_mismatch(tmp_path):
    with pytest.raises(ArtifactError, match=r"m.pt: net weights do not match its config"):
        restore(torch.nn.Linear(2, 2), {"weight": torch.zeros(3, 3)}, tmp_path / "m.pt", "net", "dvc repro x")
