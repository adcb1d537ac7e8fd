"""Time a config's backbone as the predictor runs it (eval mode, batch norms folded,
channels-last) in eager mode and in TorchScript or torch.compile graph modes.

    python benchmarks/backbone_graph_modes.py --config cpu --batch 16 --rounds 5
    python benchmarks/backbone_graph_modes.py --config cpu --compile   # needs a C++ compiler

The weights are random, with random batch-norm statistics, so that folding is not the
identity; speed does not depend on them. The modes are timed in interleaved rounds (each
round times every mode once, in order), so that the machine's drift and warm-up reach all
of them alike; each round's figure is the median of ``--iters`` forward passes, and the
median over rounds is printed, with the largest absolute difference from eager's output.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable

import torch

from cildrive.policy.network import BranchedPolicy
from cildrive.policy.predictor import fold_batch_norms
from cildrive.training.config import load_config


def _median_ms(fn: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor,
               iters: int) -> float:
    times = []
    for _ in range(iters):
        t0 = time.perf_counter()
        fn(x)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="cpu")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--iters", type=int, default=40)
    ap.add_argument("--compile", action="store_true", help="also time torch.compile")
    args = ap.parse_args()
    torch.manual_seed(0)
    cfg = load_config(args.config)
    model = BranchedPolicy(cfg.model).eval()
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.5, 0.5)
            m.running_var.uniform_(0.5, 2.0)
    fold_batch_norms(model)
    model.to(memory_format=torch.channels_last)
    backbone = model.networks[0].backbone
    x = torch.randn(args.batch, 3, cfg.model.input_height, cfg.model.input_width)
    x = x.contiguous(memory_format=torch.channels_last)
    modes: dict[str, Callable[[torch.Tensor], torch.Tensor]] = {"eager": backbone}
    compile_s = None
    with torch.no_grad():
        modes["jit.freeze"] = torch.jit.freeze(torch.jit.trace(backbone, x).eval())
        modes["jit.optimize_for_inference"] = torch.jit.optimize_for_inference(
            torch.jit.freeze(torch.jit.trace(backbone, x).eval()))
    if args.compile:
        t0 = time.perf_counter()
        compiled = torch.compile(backbone)
        with torch.inference_mode():
            compiled(x)
        compile_s = time.perf_counter() - t0
        modes["torch.compile"] = compiled
    with torch.inference_mode():
        ref = backbone(x)
        diff = {name: float((fn(x) - ref).abs().max()) for name, fn in modes.items()}
        for fn in modes.values():  # warm-up
            for _ in range(5):
                fn(x)
        rounds: dict[str, list[float]] = {name: [] for name in modes}
        for _ in range(args.rounds):
            for name, fn in modes.items():
                rounds[name].append(_median_ms(fn, x, args.iters))
    print(json.dumps({
        "config": args.config, "backbone": cfg.model.backbone, "batch": args.batch,
        "threads": torch.get_num_threads(), "compile_s": compile_s,
        "ms_median": {k: round(statistics.median(v), 2) for k, v in rounds.items()},
        "ms_rounds": {k: [round(t, 2) for t in v] for k, v in rounds.items()},
        "max_abs_diff": diff}, indent=1))


if __name__ == "__main__":
    main()
