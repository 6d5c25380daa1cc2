"""Does the attack drill learn? IPPO on ``football-attack`` (the jax backend: the fork's physics and AI), 4 seeds,
its scoring rate (the drill's normalised return: the share of 100 sampled evaluation episodes that end in a blue
goal) against steps, with the mean and 95% CI over the seeds.

    python benchmarks/football_learning.py --out DIR [--steps 10000000] [--hidden 64,64] [--epochs 8] [KEY=VALUE ...]

The paper's learner ([256, 256, 128], 8 epochs) trains at about 3.2k env-steps/s for 4 runs on this 2-core CPU
(``medoe bench football``), so 4 x 10M steps would take 3.5 hours: the default is the paper's settings (lr
4e-3 / 8e-3, entropy 4e-3, clip 0.1, gamma 0.999, lambda 0.95, 256 envs x 64 steps, full batch, 8 epochs) with
[64, 64] networks. A run folder is resumed where it stopped (SIGTERM checkpoints it). Prints the curve, the
first evaluation whose mean passes 0.5, and writes ``DIR/learning.png`` and ``DIR/learning.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from medoe.core.curves import steps_to_level  # noqa: E402
from medoe.core.io import read_jsonl  # noqa: E402
from medoe.core.stats import mean_ci95  # noqa: E402


def curve(out: Path) -> tuple[list[int], np.ndarray]:
    """(steps, [runs, evaluations]) of the scoring rate in a run folder."""
    runs = sorted(p for p in out.glob("run-*") if (p / "metrics.jsonl").is_file())
    rows = [[(r["step"], r["eval/normalised_return"]) for r in read_jsonl(p / "metrics.jsonl")
             if "eval/normalised_return" in r] for p in runs]
    n = min(len(r) for r in rows)
    return [s for s, _ in rows[0][:n]], np.array([[v for _, v in r[:n]] for r in rows])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--steps", type=int, default=10_000_000)
    ap.add_argument("--hidden", default="64,64")
    ap.add_argument("--epochs", type=int, default=8)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--report-only", action="store_true", help="read the folder, train nothing")
    args = ap.parse_args(argv)
    net = f"[{args.hidden}]"
    overrides = [f"seeds={args.seeds}", f"total_steps={args.steps}", f"algo.actor.hidden={net}",
                 f"algo.critic.hidden={net}", f"algo.n_epochs={args.epochs}", "eval.period=500_000",
                 "eval.episodes=100", "checkpoint.period=500_000", *args.overrides]
    if not args.report_only:
        from medoe.train.config import load_config
        from medoe.train.trainers import make_trainer
        cfg = load_config(ROOT / "configs" / "football" / "attack.yaml", overrides)
        make_trainer(cfg, args.out, resume=(args.out / "config.yaml").is_file(), progress="lines").run()
    steps, values = curve(args.out)
    print(f"football-attack, IPPO, MLP [{args.hidden}] x {args.epochs} epochs, {values.shape[0]} seeds "
          f"({' '.join(args.overrides) or 'the paper settings otherwise'}): scoring rate, mean ± 95% CI [min, max]")
    table = []
    for i, s in enumerate(steps):
        m, ci = mean_ci95(values[:, i])
        table.append({"step": s, "mean": float(m), "ci95": float(ci), "min": float(values[:, i].min()),
                      "max": float(values[:, i].max())})
        print(f"{s:>12,} {m:6.3f} ± {ci:.3f}  [{values[:, i].min():.2f}, {values[:, i].max():.2f}]")
    mean = values.mean(axis=0)
    first = steps_to_level(steps, mean, 0.5)
    per_run = [steps_to_level(steps, v, 0.5) for v in values]
    print(f"the mean first passes 0.5 at {first:,} steps" if first is not None else "the mean never passes 0.5")
    print(f"per seed: {per_run}")
    (args.out / "learning.json").write_text(json.dumps({"hidden": args.hidden, "epochs": args.epochs,
                                                        "overrides": args.overrides, "curve": table,
                                                        "first_step_mean_above_0.5": first,
                                                        "first_step_above_0.5_per_seed": per_run}, indent=1) + "\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.6))
    lo = [r["mean"] - r["ci95"] for r in table]
    hi = [r["mean"] + r["ci95"] for r in table]
    ax.fill_between(steps, lo, hi, alpha=0.25)
    ax.plot(steps, mean, label=f"mean of {values.shape[0]} seeds")
    for v in values:
        ax.plot(steps, v, lw=0.6, alpha=0.5, color="grey")
    ax.axhline(0.5, ls="--", lw=0.8, color="k")
    ax.set(xlabel="env steps per run", ylabel="scoring rate (100 episodes)", ylim=(0, 1),
           title=f"attack drill, IPPO [{args.hidden}] x {args.epochs} epochs (jax backend)")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out / "learning.png", dpi=90)
    print(f"wrote {args.out / 'learning.png'} and learning.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
