"""The whole DAG on tiny params (params/tiny.yaml): every stage runs through `dvc repro` and every
artifact is well-formed, with metrics in range. Runs in a copy of the project in tmp_path."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from fgcore.profiles import merged

ROOT = Path(__file__).resolve().parents[1]


def project_files() -> list[str]:
    res = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True, check=True)
    return [f for f in res.stdout.splitlines() if (ROOT / f).is_file() and not f.startswith(("artifacts/", "benchmarks/results/"))]


@pytest.fixture(scope="module")
def tiny_project(tmp_path_factory) -> Path:
    """A copy of the project with tiny params after a full `dvc repro`."""
    dest = tmp_path_factory.mktemp("e2e") / "project"
    for rel in project_files():
        (dest / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, dest / rel)
    params = merged("tiny", ROOT)
    (dest / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    (dest / "dvc.lock").unlink(missing_ok=True)
    # annotate_source reads ../shared/data in the ACRONYM profile only; the default is procedural.
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}", PYTHONHASHSEED="0")
    git_env = dict(env, GIT_AUTHOR_NAME="e2e", GIT_AUTHOR_EMAIL="e2e@example.invalid", GIT_COMMITTER_NAME="e2e", GIT_COMMITTER_EMAIL="e2e@example.invalid")
    for cmd in (["git", "init", "-q"], ["git", "add", "-A"], ["git", "commit", "-qm", "e2e snapshot"]):
        subprocess.run(cmd, cwd=dest, env=git_env, check=True)  # dvclive needs a commit
    res = subprocess.run([str(Path(sys.executable).parent / "dvc"), "repro"], cwd=dest, env=env, capture_output=True, text=True)
    if res.returncode != 0:
        pytest.fail(f"dvc repro failed ({res.returncode}):\n{res.stdout[-4000:]}\n{res.stderr[-4000:]}")
    return dest


@pytest.mark.slow
def test_every_stage_output_exists_and_is_readable(tiny_project):
    from fgcore.dataset.objects import read_objects
    from fgcore.grasps import read_grasps
    from fgcore.views import read_view_index

    a = tiny_project / "artifacts"
    objects = read_objects(a / "augment" / "objects.parquet")
    assert objects.num_rows > 0
    assert read_view_index(a / "render" / "views.parquet").num_rows > 0
    for rel in ["annotate_source/mug/source_grasps.parquet", "fit_source/mug/nsgf.pt", "fit_source/mug/field.npz",
                "train_pose/mug/model.pt", "train_completion/mug/model.pt", "train_segmentation/mug/model.pt",
                "infer_geometry/mug/geometry.parquet", "transfer/mug/targets.parquet", "evaluate/metrics.json",
                "evaluate/report.md", "evaluate/results.parquet"]:
        assert (a / rel).is_file(), rel
    labels = read_grasps(a / "annotate_source" / "mug" / "source_grasps.parquet")
    assert labels.num_rows > 0 and any(labels.column("success").to_pylist())
    # tiny networks are too weak for good grasps: check the plumbing, not the quality
    files = sorted((a / "transfer" / "mug" / "grasps").glob("*/*.parquet"))
    assert any(f.name == "antipodal_cloud.parquet" for f in files)
    for f in files:
        g = read_grasps(f)
        assert sorted(g.column("rank").to_pylist()) == list(range(g.num_rows)), f
    assert any(read_grasps(f).num_rows > 0 for f in files if f.name == "antipodal_cloud.parquet")


@pytest.mark.slow
def test_metrics_in_range_and_status_clean(tiny_project):
    m = json.loads((tiny_project / "artifacts" / "evaluate" / "metrics.json").read_text())
    assert "funcgrasp" in m and "executed" in m["funcgrasp"]
    for method, modes in m.items():
        for mode, cats in modes.items():
            for cat, v in cats.items():
                if cat == "avg":
                    continue
                for key in ("omni", "best"):
                    r = v[key]
                    assert 0.0 <= r["lo"] <= r["value"] <= r["hi"] <= 1.0, (method, mode, cat, key, r)
                assert v["objects"] >= 1
                assert v["grasps_per_object"] >= 0
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    res = subprocess.run([str(Path(sys.executable).parent / "dvc"), "status"], cwd=tiny_project, env=env, capture_output=True, text=True)
    assert res.returncode == 0 and "changed" not in res.stdout, res.stdout
