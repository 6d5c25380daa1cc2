"""The ways in for a user's environment, timed on the same task: MPE simple_spread (3 agents, 25-step
episodes) as JaxMARL's ``MultiAgentEnv`` inside the compiled loop, and as PettingZoo's (``mpe2``) ParallelEnv
stepped on the host. IPPO, MLP [64, 64], 2 epochs, the same population and batch for both.

    python benchmarks/byo_speed.py [--runs 4] [--envs 64] [--steps 100000]

Prints training env-steps/s (all runs together, compile excluded) of each, and the ratio.
"""

from __future__ import annotations

import argparse
import tempfile

from medoe.train.config import load_config
from medoe.train.trainers import make_trainer

WAYS = {
    "JaxMARL MultiAgentEnv, compiled loop": "{id: 'jaxmarl:make', env_id: MPE_simple_spread_v3, num_agents: 3}",
    "PettingZoo ParallelEnv (mpe2), host loop": "{id: 'mpe2.simple_spread_v4:parallel_env', N: 3, max_cycles: 25}",
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=4)
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=100_000, help="env steps per run")
    args = p.parse_args()
    rates = {}
    for label, env in WAYS.items():
        cfg = load_config(None, [f"env={env}", "algo.name=ippo", "algo.actor={kind: mlp, hidden: [64, 64]}",
                                 "algo.critic={kind: mlp, hidden: [64, 64]}", f"algo.n_envs={args.envs}",
                                 "algo.n_steps=25", "algo.n_epochs=2", f"seeds={args.runs}",
                                 f"total_steps={args.steps}", "eval.period=0", "eval.at_start=false",
                                 "eval.episodes=1", "checkpoint.period=0", "log.tensorboard=false"])
        with tempfile.TemporaryDirectory() as tmp:
            summary = make_trainer(cfg, tmp, progress="off").run()
        t = summary.timing
        rates[label] = t.get("training_env_steps_per_s") or t["env_steps_per_s"]
        print(f"{label:45s} {rates[label]:>10,.0f} env-steps/s  (compile {t['compile_s']:.1f} s, "
              f"{args.runs} runs x {args.envs} envs)", flush=True)
    a, b = rates.values()
    print(f"compiled / host: x{a / b:.1f}")


if __name__ == "__main__":
    main()
