"""VMAS football training speed at the study's sizes (issue 55): the 4v4 target, 16 runs, and the attack drill,
4 runs, both MLP [64, 64] x 8 epochs (256 envs x 64 steps per update: 16,384-sample full-batch updates), no
evaluation, no checkpoints. Prints env-steps/s of the training loop, the compile time, and the learner's
share: 1 - (the time the simulator alone takes for the same env steps, at the same batch) / the loop's time.

    .venv/bin/python benchmarks/football_training.py [--steps 262144] [--label now]

Uses only ``load_config`` / ``make_trainer`` / ``raw_env_rate``, so an older checkout runs it too, for a
before-and-after in one session: ``PYTHONPATH=/tmp/old/src .venv/bin/python benchmarks/football_training.py``.
"""

import argparse
import json
import tempfile
from pathlib import Path

from medoe.envs import env_config, make_env
from medoe.studies.rates import raw_env_rate
from medoe.train.config import load_config
from medoe.train.trainers import make_trainer

ROOT = Path(__file__).resolve().parents[1]
CASES = (("football", 16), ("football-attack", 4))


def train(env_id: str, runs: int, steps: int, out: Path) -> dict:
    overrides = [f"seeds={runs}", f"total_steps={steps}", "eval.period=0", "eval.at_start=false",
                 "checkpoint.period=0", "log.progress=off", "log.tensorboard=false", f"env.id={env_id}",
                 "algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]", "algo.n_epochs=8"]
    cfg = load_config(ROOT / "configs" / "football" / "attack.yaml", overrides)
    summary = make_trainer(cfg, out / env_id, progress="off").run()
    env_steps = runs * summary.steps_per_run
    rate = env_steps / summary.train_s                     # the training loop's time (the compile not included)
    simulator = raw_env_rate(make_env(env_config(env_id)), runs * cfg.algo.n_envs, n_steps=64, repeats=2,
                             with_obs=True)
    return {"env": env_id, "runs": runs, "steps_per_run": summary.steps_per_run, "env_steps_per_s": rate,
            "compile_s": summary.compile_s, "learner_share": 1 - (env_steps / simulator) / (env_steps / rate)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=262_144, help="env steps per run (default 16 updates)")
    parser.add_argument("--label", default="")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for env_id, runs in CASES:
            row = train(env_id, runs, args.steps, Path(tmp))
            print(f"{args.label:8s} {env_id:16s} {runs:3d} runs x {row['steps_per_run']:,} steps: "
                  f"{row['env_steps_per_s']:9,.0f} env-steps/s, compile {row['compile_s']:5.1f} s, "
                  f"learner {row['learner_share']:.0%} of the loop  {json.dumps(row)}", flush=True)


if __name__ == "__main__":
    main()
