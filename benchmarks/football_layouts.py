"""Observation layouts (roles vs the fork's padded) under drill -> target transfer, on a small budget.

For each layout: IPPO on the attack drill (LF, RF) with small settings, then the drill's LF and RF are put in
the 4v4 target zero-shot (LB and RB stand still) and measured two ways:

* agreement: how often each agent's greedy action on its target observation equals its greedy action on the
  drill observation of the same situation (the same world seen with only the drill's entities): 1.0 means
  the agent acts in the target as it learned to in the drill;
* zero-shot scoring: the fraction of target episodes in which blue scores, LF and RF sampling from their
  policies on their target observations, and the same acting on the drill view of the target (the extra
  agents invisible), for reference.

    .venv/bin/python benchmarks/football_layouts.py [--steps 1000000] [--seeds 2] [--envs 128]
"""

import argparse
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import torch

from medoe.envs import env_config, make_env
from medoe.train.trainers import HostTrainer
from medoe.train.config import load_config

ROOT = Path(__file__).resolve().parents[1]


def drill_view(target_env, drill_task, members):
    """Drill observations [B, n_drill, D] of the target world, seen with only ``members`` (world indices)."""
    s = target_env.scenario.entities()[:, members]                                   # [B, n_sub, 4]
    idx = torch.as_tensor(drill_task.obs_index)
    mask = torch.as_tensor(drill_task.obs_mask)[None, :, :, None]
    ego = s[:, : drill_task.n_blue]
    rel = (s[:, idx] - ego[:, :, None]) * mask
    return torch.cat([ego, rel.flatten(2)], dim=-1)


def main(steps, seeds, envs, epochs, hidden, episodes):
    root = Path(tempfile.mkdtemp(prefix="medoe-layouts-"))
    print(f"attack drill IPPO: {seeds} seeds x {envs} envs, {steps:,} steps per run, MLP {hidden}, {epochs} epochs")
    print(f"{'layout':8} {'seed':>4} {'drill return':>12} {'agreement':>10} {'P(score), target obs':>21} "
          f"{'P(score), drill view':>21}")
    for layout in ("roles", "padded"):
        cfg = load_config(ROOT / "configs/football/attack.yaml", [
            f"seeds={seeds}", f"algo.n_envs={envs}", f"total_steps={steps}", f"algo.n_epochs={epochs}",
            f"algo.actor.hidden={hidden}", f"algo.critic.hidden={hidden}", "eval.period=0", "eval.at_start=false",
            f"eval.episodes={episodes}", "checkpoint.period=0", "log.progress=off", f"env.obs_layout={layout}"])
        trainer = HostTrainer(cfg, root / layout, progress="off")
        summary = trainer.run()
        actor = trainer.final_states.params["actor"]
        algo = trainer.algo
        drill = make_env(env_config("football-attack", {"obs_layout": layout}))
        target = make_env(env_config("football", {"obs_layout": layout}))
        members = [2, 3, 4, 5, 8]     # LF, RF, RedLB, RedRB, ball in the target's world order
        for r in range(seeds):
            params = jax.tree_util.tree_map(lambda x: x[r], actor)
            policy = jax.jit(lambda o: algo.log_policy(params, o, 1.0))

            def play(view: bool, seed: int):
                env = target.make_vec(episodes, seed=seed)
                obs = env.reset()
                key = jax.random.PRNGKey(seed)
                alive = torch.ones(episodes, dtype=torch.bool)
                ret = torch.zeros(episodes)
                agree = []
                for t in range(target.max_steps):
                    own = jnp.asarray(obs[:, 2:4].numpy())
                    dv = jnp.asarray(drill_view(env, drill, members).numpy())
                    lp_own, lp_dv = policy(own), policy(dv)
                    agree.append(np.asarray(jnp.argmax(lp_own, -1) == jnp.argmax(lp_dv, -1))[alive.numpy()])
                    logits = lp_dv if view else lp_own
                    a = jax.random.categorical(jax.random.fold_in(key, t), logits)
                    acts = torch.zeros(episodes, 4, dtype=torch.int64)
                    acts[:, 2:4] = torch.as_tensor(np.array(a))
                    out = env.step(acts, auto_reset=False)
                    ret += (out.reward > 0) * alive
                    alive &= ~out.done
                    if not alive.any():
                        break
                    obs = out.obs
                return float(ret.mean()), float(np.concatenate(agree).mean())
            own_ret, agreement = play(False, 100 + r)
            view_ret, _ = play(True, 100 + r)
            drill_ret = summary.per_run[r].value("eval/team_return") / 2
            print(f"{layout:8} {r:>4} {drill_ret:>12.3f} {agreement:>10.3f} {own_ret:>21.3f} {view_ret:>21.3f}",
                  flush=True)
    print("drill return: per agent, final evaluation; P(score): LB and RB stand still in the target")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--envs", type=int, default=128)
    parser.add_argument("--epochs", type=int, default=2)
    parser.add_argument("--hidden", default="[128, 128]")
    parser.add_argument("--episodes", type=int, default=64)
    args = parser.parse_args()
    torch.set_num_threads(1)
    main(args.steps, args.seeds, args.envs, args.epochs, args.hidden, args.episodes)
