"""How close the training hot paths run to this CPU's arithmetic limit.

Run: ``python -m benchmarks.bench_limits``; writes ``benchmarks/results/limits.json``. Measures
the float32 matrix-multiply rate (2048 x 2048 ``torch.mm`` at ``base.threads`` threads,
best of 9) as the practical peak, then, for one training step of the completion U-Net and of
the pose PointNet at the default profile's sizes (``params.yaml``), the FLOPs of forward +
backward (``torch.utils.flop_counter``) and the measured step time: achieved GFLOP/s and its
ratio to the peak, for the models' math alone (random inputs of the right shapes, Adam step
included) and for the stages' own loops (their last run's ``train_seconds`` in
``artifacts/<stage>/<c>.metrics.json``: real data, batch assembly included, which
``benchmarks/profile_stages.py`` shows per function). On 17 Dec 2026 the completion step ran
about 2x slower on random inputs than in the stage on real TSDFs (not explained; denormals
ruled out with ``torch.set_flush_denormal``), so the stage figures are the ones to read.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import torch
from torch import nn
from torch.utils.flop_counter import FlopCounterMode

ROOT = Path(__file__).resolve().parents[1]


def matmul_gflops(n: int = 2048, repeats: int = 9) -> float:
    """Best float32 ``torch.mm`` rate (GFLOP/s) on (n, n) matrices."""
    a, b = torch.randn(n, n), torch.randn(n, n)
    torch.mm(a, b)
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        torch.mm(a, b)
        best = min(best, time.perf_counter() - t)
    return 2 * n**3 / best / 1e9


def measure(step, n_steps: int = 20) -> dict:
    """FLOPs of one ``step()`` (forward, backward, optimiser) and its median wall time over ``n_steps``."""
    step()  # warm up
    with FlopCounterMode(display=False) as fc:
        step()
    flops = fc.get_total_flops()
    times = []
    for _ in range(n_steps):
        t = time.perf_counter()
        step()
        times.append(time.perf_counter() - t)
    times.sort()
    med = times[len(times) // 2]
    return {"gflop_per_step": flops / 1e9, "seconds_per_step": med, "steps_per_s": 1 / med, "gflops_achieved": flops / med / 1e9}


def completion_step(batch: int, res: int, channels: int, query_points: int, decoder_hidden: int):
    from fgcore.geometry.completion import CompletionNet

    torch.manual_seed(0)
    model = CompletionNet(channels, decoder_hidden=decoder_hidden)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    x = torch.randn(batch, 2, res, res, res)
    y = (torch.rand(batch, 1, res, res, res) > 0.9).float()
    q = torch.rand(batch, query_points, 3) - 0.5
    lab = (torch.rand(batch, query_points) > 0.9).float()

    def step():
        logits, feat = model(x)
        loss = nn.functional.binary_cross_entropy_with_logits(logits, y)
        loss = loss + nn.functional.binary_cross_entropy_with_logits(model.decode(feat, q), lab)
        opt.zero_grad()
        loss.backward()
        opt.step()

    return step


def pose_step(batch: int, n_points: int, width: int):
    from fgcore.geometry.pose import PoseNet

    torch.manual_seed(0)
    model = PoseNet(width)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    pts, ray = torch.randn(batch, n_points, 3), torch.randn(batch, 3)

    def step():
        loss = model(pts, ray).square().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    return step


def stage_rates(stage: str, iterations: int) -> dict:
    """{category: training iterations per second} from ``artifacts/<stage>/<c>.metrics.json``
    (``train_seconds``, written by the last run of the stage); {} when absent."""
    out = {}
    for m in sorted((ROOT / "artifacts" / stage).glob("*.metrics.json")):
        sec = json.loads(m.read_text()).get("train_seconds")
        if sec:
            out[m.name.removesuffix(".metrics.json")] = iterations / sec
    return out


def main() -> None:
    import yaml

    p = yaml.safe_load((ROOT / "params.yaml").read_text())
    threads = int(p["base"].get("threads", 2))
    torch.set_num_threads(threads)
    c, q = p["train_completion"], p["train_pose"]
    peak = matmul_gflops()
    rows = {
        "train_completion": measure(completion_step(c["batch_size"], c["resolution"], c["channels"], c["query_points"], c["decoder_hidden"])),
        "train_pose": measure(pose_step(q["batch_size"], q["n_points"], q["width"])),
    }
    for name, r in rows.items():
        r["ratio_to_matmul_peak"] = r["gflops_achieved"] / peak
        stage = stage_rates(name, p[name]["iterations"])
        if stage:  # the stage's own training loop (real data, batch assembly included)
            r["stage_iterations_per_s"] = stage
            r["stage_gflops"] = {c: r["gflop_per_step"] * v for c, v in stage.items()}
            r["stage_ratio_to_matmul_peak"] = {c: r["gflop_per_step"] * v / peak for c, v in stage.items()}
    out = {"threads": threads, "cpus": os.cpu_count(), "load_average_1min": os.getloadavg()[0],
           "matmul_gflops_peak": peak, "steps": rows,
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    path = ROOT / "benchmarks/results/limits.json"
    path.write_text(json.dumps(out, indent=1))
    print(f"matmul peak {peak:.1f} GFLOP/s ({threads} threads)")
    for k, r in rows.items():
        print(f"{k}: {r['gflop_per_step']:.2f} GFLOP/step, {r['steps_per_s']:.1f} steps/s, {r['gflops_achieved']:.1f} GFLOP/s = "
              f"{100 * r['ratio_to_matmul_peak']:.0f} % of the matmul rate (random inputs)")
        for c, v in r.get("stage_iterations_per_s", {}).items():
            print(f"  stage {c}: {v:.1f} it/s = {100 * r['stage_ratio_to_matmul_peak'][c]:.0f} % of the matmul rate")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
