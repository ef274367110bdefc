"""One training step of the completion U-Net with channels-last against default-layout activations (measured, not shipped).

Run: ``python -m benchmarks.bench_completion_layout [--repeats 5] [--steps 20]``; writes
``benchmarks/results/completion_layout.json``. The step is the stage's (``train_completion`` at
the default profile's sizes from ``params.yaml``: batch, resolution, channels, decoder points;
forward, both losses' inputs, backward, Adam), on a TSDF-like input (values +-1, an observed
flag), at ``base.threads`` threads: ``CompletionNet.forward`` as shipped (default layout) against
the same forward on an input converted to ``torch.channels_last_3d`` (every convolution then runs
on oneDNN's channels-last 3D kernels and its output stays channels-last). Alternating repeats, median seconds per step of
each. The stage's own loop (batch assembly, losses, metrics) gains less than the step alone, and
the change moved the trained weights in the last bits and with them Table I and the predict demo
(docs/geometry.md, 18 Dec 2026), so the model keeps the default layout.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import torch
import yaml

ROOT = Path(__file__).resolve().parents[1]


def make_step(cfg: dict, channels_last: bool):
    """A closure running one training step of a fresh seeded network (default-profile sizes)."""
    from fgcore.geometry.completion import CompletionNet

    torch.manual_seed(0)
    net = CompletionNet(cfg["channels"], decoder_hidden=cfg["decoder_hidden"], out_resolution=cfg["out_resolution"])
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    r, b = cfg["resolution"], cfg["batch_size"]
    g = torch.Generator().manual_seed(0)
    x = torch.stack([torch.where(torch.rand(b, r, r, r, generator=g) > 0.5, 1.0, -1.0),
                     (torch.rand(b, r, r, r, generator=g) > 0.7).float()], 1)
    y = (torch.rand(b, 1, r, r, r, generator=g) > 0.9).float()
    q = torch.rand(b, cfg["query_points"], 3, generator=g) - 0.5
    lab = (torch.rand(b, cfg["query_points"], generator=g) > 0.8).float()
    fwd = (lambda v: net(v.contiguous(memory_format=torch.channels_last_3d))) if channels_last else net

    def step():
        logits, feat = fwd(x)
        loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, y)
        loss = loss + torch.nn.functional.binary_cross_entropy_with_logits(net.decode(feat, q), lab)
        opt.zero_grad()
        loss.backward()
        opt.step()

    return step


def seconds_per_step(step, n: int) -> float:
    for _ in range(3):
        step()
    t = time.perf_counter()
    for _ in range(n):
        step()
    return (time.perf_counter() - t) / n


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--params", default=str(ROOT / "params.yaml"))
    ap.add_argument("--out", default=str(ROOT / "benchmarks/results/completion_layout.json"))
    args = ap.parse_args(argv)
    params = yaml.safe_load(Path(args.params).read_text())
    cfg = params["train_completion"]
    threads = int(params.get("base", {}).get("threads", 2))
    torch.set_num_threads(threads)
    times = {"default": [], "channels_last": []}
    for _ in range(args.repeats):
        for name in times:
            times[name].append(seconds_per_step(make_step(cfg, name == "channels_last"), args.steps))
    med = {k: sorted(v)[len(v) // 2] for k, v in times.items()}
    out = {"benchmark": "completion_layout", "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "cpus": os.cpu_count(), "threads": threads, "load_average_1min_at_start": os.getloadavg()[0],
           "sizes": {k: cfg[k] for k in ("batch_size", "resolution", "channels", "query_points", "decoder_hidden")},
           "seconds_per_step": times, "median_seconds_per_step": med,
           "speedup": med["default"] / med["channels_last"]}
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(f"default {med['default']:.4f} s/step, channels-last {med['channels_last']:.4f} s/step "
          f"({out['speedup']:.2f}x); wrote {args.out}")


if __name__ == "__main__":
    main()
