"""The ``funcgrasp`` CLI as a user meets it: a killed stage reruns to the same bytes, a full disk
or an unreadable file is one line on stderr with exit 2 and nothing partial left."""

from __future__ import annotations

import errno
import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TINY = "base: {seed: 0, threads: 1, categories: [bowl]}\naugment: {n_base: {mug: 2, bowl: 3, bottle: 2}, test_fraction: 0.34}\n"


def _digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _augment(tmp_path: Path, out: Path) -> subprocess.Popen:
    params = tmp_path / "params.yaml"
    params.write_text(TINY)
    env = dict(os.environ, PYTHONHASHSEED="0")
    return subprocess.Popen([sys.executable, "-m", "fgcore.cli", "augment", "--params", str(params), "--out", str(out)],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_kill_9_then_rerun_gives_the_same_bytes_and_no_leftovers(tmp_path):
    import shutil

    out = tmp_path / "artifacts" / "augment"  # objects.parquet records paths: same folder for both runs
    proc = _augment(tmp_path, out)
    assert proc.wait(timeout=300) == 0, proc.stderr.read()
    clean = _digest(out)
    shutil.rmtree(out)
    proc = _augment(tmp_path, out)
    deadline = time.time() + 300
    while not any(out.parent.glob(".augment.*.tmp")) if out.parent.exists() else True:
        assert proc.poll() is None, "the stage ended before its temporary folder appeared"
        assert time.time() < deadline
        time.sleep(0.05)
    time.sleep(0.5)  # let it write part of its output
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not out.exists() and any(out.parent.glob(".augment.*.tmp"))  # killed mid-way: nothing half-written
    proc = _augment(tmp_path, out)
    assert proc.wait(timeout=300) == 0, proc.stderr.read()
    assert _digest(out) == clean
    assert sorted(p.name for p in out.parent.iterdir()) == ["augment"]  # the killed run's temporary is gone


def test_disk_full_is_one_line_and_leaves_nothing(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    import fgcore.artifacts
    from fgcore import cli

    def full(table, where, **kw):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(where))

    monkeypatch.setattr(fgcore.artifacts.pq, "write_table", full)
    params = tmp_path / "params.yaml"
    params.write_text(TINY)
    cli._register()
    res = CliRunner().invoke(cli.app, ["augment", "--params", str(params), "--out", str(tmp_path / "out" / "augment")])
    assert res.exit_code == 2, res.output
    errors = [line for line in res.output.splitlines() if line.startswith("error:")]  # besides the progress bars
    assert len(errors) == 1 and "objects.parquet" in errors[0] and "no space left on device" in errors[0]
    assert "Traceback" not in res.output
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == []


def test_unreadable_input_is_one_line(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root reads any file")
    params = tmp_path / "params.yaml"
    params.write_text(TINY)
    params.chmod(0)
    res = subprocess.run([sys.executable, "-m", "fgcore.cli", "augment", "--params", str(params), "--out", str(tmp_path / "o")],
                         cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 2 and res.stderr.strip().count("\n") == 0 and "permission denied" in res.stderr


@pytest.mark.parametrize("target", ["params", "intrinsics"])
def test_permission_denied_is_one_line(tmp_path, monkeypatch, target):
    """Whoever runs the tests (root reads everything), a file the OS refuses gives one line."""
    from typer.testing import CliRunner

    from fgcore import cli

    denied = tmp_path / ("params.yaml" if target == "params" else "K.json")
    denied.write_text("base: {}\n" if target == "params" else "{}")
    real_read_text = Path.read_text

    def refuse(self, *a, **k):
        if self == denied:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))
        return real_read_text(self, *a, **k)

    monkeypatch.setattr(Path, "read_text", refuse)
    monkeypatch.chdir(tmp_path)
    cli._register()
    if target == "params":
        args = ["augment", "--params", str(denied), "--out", str(tmp_path / "out")]
    else:
        import numpy as np

        np.save(tmp_path / "d.npy", np.full((48, 64), 0.8, np.float32))
        (tmp_path / "b").mkdir()
        args = ["predict", "--category", "mug", "--depth", "d.npy", "--intrinsics", str(denied), "--bundle", "b",
                "--params", str(tmp_path / "p.yaml"), "--out", "out"]
        (tmp_path / "p.yaml").write_text("{}\n")
        from fgcore.predict import Bundle

        for path, _ in Bundle(tmp_path / "b").files("mug").values():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(b"")
    res = CliRunner().invoke(cli.app, args)
    errors = [line for line in res.stderr.splitlines() if line.startswith("error:")]
    assert res.exit_code == 2 and len(errors) == 1, res.output[-1500:]
    assert str(denied) in errors[0] and "ermission denied" in errors[0], errors[0]
    assert "Traceback" not in res.output
