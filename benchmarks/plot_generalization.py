"""The generalization study's curve and table (docs/generalization.md, "The study").

Reads what ``benchmarks/generalization_study.sh OUT`` wrote: each point's benchmark rows
(``OUT/<point>/recipe.json``, stage ``benchmark``; ``OUT/n50_no_dagger/report.json``)
and draws success on cildrive-v1's unseen splits against the number of generated
training scenes, in the manner of PGDrive's generalization curve (log x axis), the
ablations as separate markers at their scene count and both seeds of the last point.
Prints the table the doc shows (Markdown). Points not run yet are left out.

    python benchmarks/plot_generalization.py OUT docs/generalization.png
"""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

SPLITS = ("unseen-layout", "unseen-appearance")
CURVE = (("n1", 1), ("n10", 10), ("n50", 50), ("n200", 200))
SEEDS = (("n200", 200), ("n200_seed1", 200))
ABLATIONS = (("n50_no_appearance", "no appearance randomisation", "s"),
             ("n50_no_dagger", "no DAgger (round 0)", "v"),
             ("n50_cnn_l", "backbone cil_cnn_l", "D"))


def rows_of(out: Path, name: str) -> dict[str, dict[str, Any]] | None:
    """The point's policy rows by split, or None when it has not been run."""
    recipe, report = out / name / "recipe.json", out / name / "report.json"
    if recipe.exists():
        stage = json.loads(recipe.read_text(encoding="utf-8"))["stages"].get("benchmark")
        rows = stage["rows"] if stage else None
    elif report.exists():
        rows = json.loads(report.read_text(encoding="utf-8"))["rows"]
    else:
        return None
    if not rows:
        return None
    return {r["split"]: r for r in rows if r.get("driver", "policy") != "expert"}


def lot_dressings(out: Path, name: str) -> str:
    """Successes over runs on unseen-appearance's built-in parking lot dressings."""
    folder = out / name / "benchmark" if (out / name / "recipe.json").exists() else out / name
    runs = ok = 0
    split = folder / "results" / "policy" / "unseen-appearance"
    for f in sorted(split.glob("parking_lot_*.json")):
        report = json.loads(f.read_text(encoding="utf-8"))
        runs += int(report["runs"])
        ok += round(float(report["success_rate"]) * int(report["runs"]))
    return f"{ok}/{runs}" if runs else "-"


def stage_seconds(out: Path, name: str) -> float | None:
    recipe = out / name / "recipe.json"
    if not recipe.exists():
        return None
    stages = json.loads(recipe.read_text(encoding="utf-8"))["stages"]
    return sum(float(v.get("seconds", 0.0)) for v in stages.values() if isinstance(v, dict))


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    out, figure = Path(argv[0]), Path(argv[1])
    fig, axes = plt.subplots(1, len(SPLITS), figsize=(9, 3.6), sharey=True)
    print("| point | scenes | " + " | ".join(f"{s} success % (crashes /100)" for s in SPLITS)
          + " | of it, the built-in lot's dressings | runs | recipe wall time |")
    print("|---|---|" + "---|" * len(SPLITS) + "---|---|---|")
    points = [*CURVE, SEEDS[1], *((name, 50) for name, _, _ in ABLATIONS)]
    for name, count in points:
        rows = rows_of(out, name)
        if rows is None:
            continue
        cells = [f"{rows[s]['success_pct']:.1f} ({rows[s]['crashes_per_100']:.1f})"
                 for s in SPLITS]
        seconds = stage_seconds(out, name)
        wall = f"{seconds / 60:.0f} min" if seconds else "(evaluation only)"
        runs = "+".join(str(rows[s]["runs"]) for s in SPLITS)
        print(f"| {name} | {count} | " + " | ".join(cells)
              + f" | {lot_dressings(out, name)} | {runs} | {wall} |")

    for ax, split in zip(axes, SPLITS, strict=True):
        xs, ys = [], []
        for name, count in CURVE:
            rows = rows_of(out, name)
            if rows is not None:
                xs.append(count)
                ys.append(rows[split]["success_pct"])
        ax.plot(xs, ys, "o-", color="tab:blue", label="recipe (seed 0)")
        seeds = [r[split]["success_pct"] for r in (rows_of(out, n) for n, _ in SEEDS) if r]
        if len(seeds) > 1:
            ax.errorbar([200], [statistics.mean(seeds)], yerr=[[statistics.mean(seeds)
                        - min(seeds)], [max(seeds) - statistics.mean(seeds)]], fmt="_",
                        color="black", capsize=5, label=f"{len(seeds)} seeds: range")
        for i, (name, label, marker) in enumerate(ABLATIONS):
            rows = rows_of(out, name)
            if rows is not None:  # spread sideways a little, so that equal values show
                ax.plot([50 * 1.12 ** (i - 1)], [rows[split]["success_pct"]], marker,
                        linestyle="none",
                        label=label, alpha=0.8)
        ax.set_xscale("log")
        ax.minorticks_off()
        ax.set_xticks([1, 10, 50, 200], ["1", "10", "50", "200"])
        ax.set_title(f"cildrive-v1 {split}")
        ax.set_xlabel("generated training scenes")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success on the split [%]")
    axes[0].set_ylim(0, 100)
    axes[0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Success on unseen scenes against the number of training scenes "
                 "(200 expert episodes each, runs-scale 0.25)", fontsize=9)
    fig.tight_layout()
    figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(figure, dpi=110, metadata={"Software": None})
    print(f"\nwrote {figure}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
