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


def repro_copy(dest: Path, params: dict) -> Path:
    """A copy of the project in ``dest`` with ``params`` as its params.yaml after a full `dvc repro`."""
    for rel in project_files():
        (dest / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, dest / rel)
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


@pytest.fixture(scope="module")
def tiny_project(tmp_path_factory) -> Path:
    """A copy of the project with tiny params after a full `dvc repro`."""
    return repro_copy(tmp_path_factory.mktemp("e2e") / "project", merged("tiny", ROOT))


def write_cans(folder: Path, n: int = 3) -> None:
    """``n`` closed cylinders and bevelled cans of different sizes, z up, in cm (a unit the
    pipeline must scale into the category's size), as STL and OBJ files."""
    import numpy as np
    import trimesh

    folder.mkdir(parents=True)
    rng = np.random.default_rng(7)
    for i in range(n):
        r, h = rng.uniform(2.0, 2.5), rng.uniform(10.0, 12.0)  # at most 6 cm across once scaled: fits the hand
        if i % 2:
            profile = [(0, 0), (r * 0.85, 0), (r, 0.8), (r, h - 0.8), (r * 0.85, h), (0, h)]
            mesh = trimesh.creation.revolve(np.array(profile), sections=48)
        else:
            mesh = trimesh.creation.cylinder(radius=r, height=h, sections=48)
        mesh.export(folder / f"can_{i}.{'stl' if i % 2 else 'obj'}")


@pytest.fixture(scope="module")
def new_category_project(tmp_path_factory) -> Path:
    """The tiny DAG on a category the code has never heard of: an entry under ``categories`` whose
    meshes are a folder the test writes, nothing else."""
    root = tmp_path_factory.mktemp("e2e_new")
    write_cans(root / "cans")
    params = merged("tiny", ROOT)
    params["base"]["categories"] = ["can"]
    params["categories"] = {"can": {"generator": "", "mesh_folder": str(root / "cans"), "up_axis": "z", "front": "none",
                                    "symmetric": True, "size": [0.09, 0.12], "size_measure": "height", "variants": "stretch"}}
    params["augment"]["n_base"] = {"can": 3}
    return repro_copy(root / "project", params)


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
    from fgcore.sim.decompose import valid_parts_file

    carried = list((a / "fit_source" / "mug" / "decomp").glob("*.obj"))  # the source's simulator object travels with the fit
    assert len(carried) == 1 and valid_parts_file(carried[0])
    # tiny networks are too weak for good grasps: check the plumbing, not the quality
    files = sorted((a / "transfer" / "mug" / "grasps").glob("*/*.parquet"))
    assert any(f.name == "antipodal_cloud.parquet" for f in files)
    for f in files:
        g = read_grasps(f)
        assert sorted(g.column("rank").to_pylist()) == list(range(g.num_rows)), f
    assert any(read_grasps(f).num_rows > 0 for f in files if f.name == "antipodal_cloud.parquet")
    # the real test set: one ACRONYM mug (params/tiny.yaml's limit) where ../shared/data is present, else recorded absent
    from fgcore.artifacts import read_table
    from fgcore.evaluation.real import DEFAULT_ROOT
    from fgcore.schemas import REAL_SCHEMA

    real = json.loads((a / "evaluate_real" / "mug.metrics.json").read_text())
    n_rows = read_table(a / "evaluate_real" / "mug" / "rows.parquet", REAL_SCHEMA).num_rows
    ev = json.loads((a / "evaluate" / "metrics.json").read_text())["real"]
    report = (a / "evaluate" / "report.md").read_text()
    if any(DEFAULT_ROOT.glob("grasps/Mug_*.h5")):
        assert real["available"] and real["objects"] == 1 and n_rows == 1 and ev["available"]
        assert 0.0 <= ev["all"]["coverage_mean"] <= 1.0 and "| mug | FuncGrasp |" in report
        p = ev["all"]["label_precision"]  # None where the tiny networks found no grasp on the real mug
        assert (p is None) == (ev["all"]["grasps_per_view"] == 0) and (p is None or 0.0 <= p <= 1.0)
    else:
        assert not real["available"] and n_rows == 0 and not ev["available"] and "No real data" in report


@pytest.mark.slow
def test_metrics_in_range_and_status_clean(tiny_project):
    m = json.loads((tiny_project / "artifacts" / "evaluate" / "metrics.json").read_text())
    assert "funcgrasp" in m and "executed" in m["funcgrasp"]
    for method, modes in m.items():
        if method == "real":  # the real test set's headline figures (evaluate_real), not a method
            continue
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


@pytest.mark.slow
def test_a_new_category_runs_end_to_end(new_category_project):
    """Every stage ran for "can" (a params.yaml entry and a mesh folder, no code): its objects are
    scaled into the registry's size, labelled, trained, transferred and evaluated."""
    from fgcore.dataset.objects import read_objects

    a = new_category_project / "artifacts"
    rows = [r for r in read_objects(a / "augment" / "objects.parquet").to_pylist() if r["mesh_path"]]
    assert {r["category"] for r in rows} == {"can"} and len(rows) == 3 * 5  # 3 meshes x (orig + 4 stretches)
    for r in rows:
        if r["augmentation"] == "orig":
            assert 0.09 - 1e-6 <= r["extents"][2] <= 0.12 + 1e-6, r  # cm meshes scaled into [0.09, 0.12] m
    for rel in ["annotate_source/can/source_grasps.parquet", "train_pose/can/model.pt", "train_completion/can/model.pt",
                "infer_geometry/can/geometry.parquet", "fit_primitives/can/decoder.pt", "train_segmentation/can/model.pt",
                "fit_source/can/nsgf.pt", "transfer/can/targets.parquet"]:
        assert (a / rel).is_file(), rel
    m = json.loads((a / "evaluate" / "metrics.json").read_text())
    assert "can" in m["funcgrasp"]["executed"] and m["funcgrasp"]["executed"]["can"]["objects"] >= 1
    # dvc.yaml names no category: each matrix stage's metrics (beside its folder) reach `dvc metrics show`
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    res = subprocess.run([str(Path(sys.executable).parent / "dvc"), "metrics", "show", "--json"], cwd=new_category_project,
                         env=env, capture_output=True, text=True, check=True)
    shown = set(json.loads(res.stdout)[""]["data"])
    for stage in ("annotate_source", "train_pose", "train_completion", "infer_geometry", "fit_source", "fit_primitives",
                  "train_segmentation", "transfer"):
        assert f"artifacts/{stage}/can.metrics.json" in shown, (stage, sorted(shown))
