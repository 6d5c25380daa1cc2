"""Observation layouts (roles vs the fork's padded) under drill -> target transfer, on a small budget.

For each layout: IPPO on the attack drill (LF, RF) with small settings, then the drill's LF and RF are put in
the 4v4 target zero-shot (LB and RB stand still) and measured two ways:

* agreement: how often each agent's greedy action on its target observation equals its greedy action on the
  drill observation of the same situation (the same world seen with only the drill's entities): 1.0 means
  the agent acts in the target as it learned to in the drill;
* zero-shot scoring: the fraction of target episodes in which blue scores, LF and RF sampling from their
  policies on their target observations, and the same acting on the drill view of the target (the extra
  agents invisible), for reference.

Both the training and the target episodes run on the JAX football (``env.backend: jax``, the default): the
drill trains in the compiled loop, and the target's episodes are one compiled scan of ``FootballEnv.step_env``
over a batch of episodes (no auto-reset; an episode's steps after its end are masked out).

    .venv/bin/python benchmarks/football_layouts.py [--steps 1000000] [--seeds 2] [--envs 128]
"""

import argparse
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp

from medoe.envs import env_config, make_env
from medoe.train.config import load_config
from medoe.train.trainers import make_trainer

ROOT = Path(__file__).resolve().parents[1]


def world(env) -> list[str]:
    """The env's world order: blue agents, red agents, the ball."""
    return [*env.cfg.agents, *env.cfg.opponents, "ball"]


def drill_view(state, drill, members):
    """Drill observations [B, n_drill, D] of target states ``state`` (a batch), seen with only ``members``
    (target world indices of the drill's world, in its order), laid out as ``FootballEnv`` lays them out."""
    s = jnp.concatenate([state.pos, state.vel], axis=-1)[:, members]                    # [B, n_sub, 4]
    ego = s[:, : drill.n_blue]
    rel = (s[:, drill.obs_index] - ego[:, :, None]) * drill.obs_mask[None, :, :, None]
    return jnp.concatenate([ego, rel.reshape(*ego.shape[:2], -1)], axis=-1)


def play_fn(algo, target, drill, episodes: int):
    """A compiled function (actor params, seed, view) -> (P(blue scores), agreement) over ``episodes`` target
    episodes; ``view``: LF and RF act on the drill view of the target instead of their own observations."""
    members = jnp.asarray([world(target).index(e) for e in world(drill)])
    blue = jnp.asarray([target.agents.index(a) for a in drill.agents])       # LF, RF among the target's agents
    step = jax.vmap(target.step_env)

    def policy(params, obs):
        return algo.log_policy(params, algo.actor_input(obs), 1.0)

    @jax.jit
    def play(params, seed, view):
        k_reset, key = jax.random.split(jax.random.PRNGKey(seed))
        obs, state = jax.vmap(target.reset)(jax.random.split(k_reset, episodes))

        def body(carry, t):
            obs, state, alive, scored, agree, seen = carry
            lp_own, lp_dv = policy(params, obs[:, blue]), policy(params, drill_view(state, drill, members))
            same = (jnp.argmax(lp_own, -1) == jnp.argmax(lp_dv, -1)) & alive[:, None]    # [B, 2], live ones
            agree, seen = agree + same.sum(), seen + same.shape[1] * alive.sum()
            logits = jnp.where(view, lp_dv, lp_own)
            k_act, k_env = jax.random.split(jax.random.fold_in(key, t))
            a = jax.random.categorical(k_act, logits)                                     # [B, 2]
            acts = jnp.zeros((episodes, target.n_agents), jnp.int32).at[:, blue].set(a)   # LB, RB: no-op
            obs, state, reward, terminated, truncated = step(jax.random.split(k_env, episodes), state, acts)
            scored = scored | (alive & (reward[:, 0] > 0))
            alive = alive & ~(terminated | truncated)
            return (obs, state, alive, scored, agree, seen), None

        init = (obs, state, jnp.ones(episodes, bool), jnp.zeros(episodes, bool), jnp.int32(0), jnp.int32(0))
        (_, _, _, scored, agree, seen), _ = jax.lax.scan(body, init, jnp.arange(target.max_steps))
        return scored.mean(), agree / jnp.maximum(seen, 1)

    return play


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
        trainer = make_trainer(cfg, root / layout, progress="off")
        summary = trainer.run()
        actor = trainer.final_states.params["actor"]
        drill = make_env(env_config("football-attack", {"obs_layout": layout}))
        target = make_env(env_config("football", {"obs_layout": layout}))
        play = play_fn(trainer.algo, target, drill, episodes)
        for r in range(seeds):
            params = jax.tree_util.tree_map(lambda x: x[r], actor)
            own_ret, agreement = (float(x) for x in play(params, 100 + r, False))
            view_ret, _ = (float(x) for x in play(params, 100 + r, True))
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
    main(args.steps, args.seeds, args.envs, args.epochs, args.hidden, args.episodes)
