"""The football drills' learning curves in both units, beside the authors' zoo (issue 56): every run's
evaluations from its ``metrics.jsonl`` (``eval/normalised_return`` and ``eval/team_return``), one thin line per
run and the runs' mean, for each population folder given, with the authors' zoo returns as horizontal lines
(attack: team returns 0.81, 0.80, 0.75, 0.73, normalised 0.405 down to 0.365) or a shaded range (defence:
-0.01 down to -0.11, normalised 0.995 down to 0.945).

    .venv/bin/python benchmarks/football_drill_curves.py --attack POP [--defence POP] [--anchor POP] --out PNG

POP is a population folder of ``medoe train`` or of a curriculum's source stage (``run-000/metrics.jsonl``, ...).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from medoe.core.io import save_figure

#: the authors' zoo comments (fst/configs/zoo_att, zoo_def), team returns: attack, its four seeds; defence, the
#: range its comments give ("def -0.01 @ 10M" down to -0.11; the two between are not known to us)
ZOO = {"attack": [0.81, 0.80, 0.75, 0.73], "defence": [-0.01, -0.11]}
#: team return -> normalised return, per drill (docs/environments.md, "The authors' unit")
TO_NORMALISED = {"attack": lambda r: r / 2, "defence": lambda r: 1 + r / 2}


def runs_of(population: Path) -> list[dict]:
    """Each run's evaluations: {"step": [...], "normalised_return": [...], "team_return": [...]}."""
    runs = []
    for metrics in sorted(population.glob("run-*/metrics.jsonl")):
        rows = [json.loads(line) for line in metrics.read_text().splitlines() if line.strip()]
        rows = [r for r in rows if "eval/normalised_return" in r]
        runs.append({"step": [r["step"] for r in rows],
                     "normalised_return": [r["eval/normalised_return"] for r in rows],
                     "team_return": [r["eval/team_return"] for r in rows]})
    if not runs:
        raise SystemExit(f"{population}: no run-*/metrics.jsonl with evaluations")
    return runs


def panel(ax, runs: list[dict], unit: str, colour: str, label: str) -> None:
    for run in runs:
        ax.plot(np.array(run["step"]) / 1e6, run[unit], color=colour, lw=0.6, alpha=0.45)
    n = min(len(run["step"]) for run in runs)
    mean = np.mean([run[unit][:n] for run in runs], axis=0)
    ax.plot(np.array(runs[0]["step"][:n]) / 1e6, mean, color=colour, lw=1.8, label=f"{label} ({len(runs)} runs)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--attack", type=Path, required=True)
    parser.add_argument("--defence", type=Path, default=None)
    parser.add_argument("--anchor", type=Path, default=None, help="an attack population at the paper's networks")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    drills = [("attack", args.attack)] + ([("defence", args.defence)] if args.defence else [])
    fig, axes = plt.subplots(len(drills), 2, figsize=(11, 3.6 * len(drills)), squeeze=False)
    for row, (drill, population) in zip(axes, drills):
        for ax, unit in zip(row, ("normalised_return", "team_return")):
            panel(ax, runs_of(population), unit, "tab:blue", "ours, [64, 64]")
            if drill == "attack" and args.anchor is not None:
                panel(ax, runs_of(args.anchor), unit, "tab:orange", "ours, [256, 256, 128]")
            convert = TO_NORMALISED[drill] if unit == "normalised_return" else (lambda r: r)
            if drill == "attack":
                for k, value in enumerate(ZOO[drill]):
                    ax.axhline(convert(value), color="grey", lw=0.7, ls=":",
                               label="the authors' zoo (4 seeds)" if k == 0 else None)
            else:
                ax.axhspan(*sorted(convert(v) for v in ZOO[drill]), color="grey", alpha=0.25,
                           label="the authors' zoo (its range)")
            ax.set_title(f"{drill} drill: {'normalised return' if unit == 'normalised_return' else 'team return'}")
            ax.set_xlabel("env steps per run (M)")
            ax.legend(fontsize=7, loc="lower right")
            ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
