"""What a scripted defence achieves in the football defence drill (issue 56): is conceding in 0.5-5.5% of
episodes, the authors' zoo range, within reach of our reconstruction of the drill at all?

    .venv/bin/python benchmarks/football_scripted_defence.py [--episodes 2000] [--seed 11] [--json FILE]
        [--zoo ZOO]          # also every football-defence team of the zoo ZOO, on the same episodes

Blue (LB, RB) plays scripted policies against the fork's AI attackers (RedLF, RedRF), every episode to its
end (a goal conceded, the ball cleared past halfway, or 1,024 steps): ``still`` (no-op), ``random``,
``chase`` (both get behind the ball and push it towards red's goal: the fidelity benchmark's policy),
``keeper_chase`` (the agent nearer the ball chases, the other keeps goal on the line from the goal's centre
to the ball) and ``wall`` (both on that line, never going for the ball: a time-out concedes nothing). Prints, per
policy, the share of episodes conceded (95% Wilson CI), cleared and timed out, the normalised return
(1 - conceded) and the team return (-2 x conceded, the authors' unit), and how early the goals came: the
share of all episodes conceded within 10, 20 and 40 steps of the kick-off, and how often a team keeps goal:
the share of its steps with the blue agent farther from the ball within 0.3 of its own goal's centre. Movement
is the five discrete actions: along the larger of the two gaps to the policy's target point, corrected by the
agent's velocity.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from football_fidelity import chase_actions, wilson    # this folder's fidelity benchmark: its policy, its CI
from medoe.envs import env_config, make_env

POLICIES = ("still", "random", "chase", "keeper_chase", "wall")
EARLY = (10, 20, 40)


def towards(target, pos, vel, tol=0.02, lead=1.0):
    """The discrete action [E, n] that moves agents at ``pos`` (velocity ``vel``) towards ``target``: along
    the larger gap of ``target - (pos + lead * vel)``, no-op within ``tol``."""
    d = target - (pos + lead * vel)
    dx, dy = d[..., 0], d[..., 1]
    a = jnp.where(jnp.abs(dx) >= jnp.abs(dy), jnp.where(dx > 0, 2, 1), jnp.where(dy > 0, 4, 3))
    return jnp.where(jnp.hypot(dx, dy) < tol, 0, a).astype(jnp.int32)


def behind_ball(ball, aim, gap=0.045):
    """The point ``gap`` behind the ball on the line from ``aim`` through it (where a push sends it to ``aim``)."""
    g = aim - ball
    return ball - gap * g / jnp.linalg.norm(g, axis=-1, keepdims=True)


def on_goal_line(ball, goal, distance):
    """The point ``distance`` from the goal's centre towards the ball."""
    g = ball - goal
    return goal + distance * g / jnp.maximum(jnp.linalg.norm(g, axis=-1, keepdims=True), 1e-6)


def actions_of(policy: str, env, state, key):
    nb = env.n_blue
    pos, vel = state.pos[:, :nb], state.vel[:, :nb]
    ball = state.pos[:, -1]
    own_goal = jnp.array([-env.cfg.pitch_length / 2, 0.0], jnp.float32)
    their_goal = -own_goal
    if policy == "still":
        return jnp.zeros(pos.shape[:2], jnp.int32)
    if policy == "random":
        return jax.random.randint(key, pos.shape[:2], 0, 5)
    chase_point = behind_ball(ball, their_goal)
    if policy == "chase":
        return chase_actions(env, state)
    keeper_point = on_goal_line(ball, own_goal, 0.12)
    if policy == "keeper_chase":
        chaser = jnp.argmin(jnp.linalg.norm(pos - ball[:, None], axis=-1), axis=1)            # [E]
        targets = jnp.where((jnp.arange(nb)[None] == chaser[:, None])[..., None], chase_point[:, None],
                            keeper_point[:, None])
        act = towards(targets, pos, vel)
        near = jnp.hypot(*(targets - pos).transpose(2, 0, 1)) < 0.02
        return jnp.where(near & (jnp.arange(nb)[None] == chaser[:, None]), 2, act)
    if policy == "wall":
        targets = jnp.stack([keeper_point, on_goal_line(ball, own_goal, 0.3)], axis=1)
        return towards(targets, pos, vel)
    raise ValueError(f"policy: got {policy!r}; expected one of {', '.join(POLICIES)}")


def keeping(env, state):
    """[E] whether the blue agent farther from the ball is within 0.3 of blue's goal's centre."""
    nb = env.n_blue
    pos, ball = state.pos[:, :nb], state.pos[:, -1]
    farther = jnp.argmax(jnp.linalg.norm(pos - ball[:, None], axis=-1), axis=1)
    back = jnp.take_along_axis(pos, farther[:, None, None], axis=1)[:, 0]
    return jnp.linalg.norm(back - jnp.array([-env.cfg.pitch_length / 2, 0.0], jnp.float32), axis=-1) < 0.3


def episodes(env, policy, n: int, seed: int, name: str | None = None) -> dict:
    """``n`` episodes of ``policy`` (a name of ``POLICIES``, or an ``api.Policy``: a trained team, acting as its
    evaluation does), side by side, each counted once when it ends."""
    key = jax.random.PRNGKey(seed)
    obs, state = env.reset_batch(jax.random.split(key, n))

    def one(carry, k):
        state, obs, alive, outcome, length, kept = carry
        ka, ks = jax.random.split(k)
        actions = actions_of(policy, env, state, ka) if isinstance(policy, str) else policy.act(obs, ka)
        kept = kept + (alive & keeping(env, state))
        obs, state, reward, done, info = env.step_batch(jax.random.split(ks, n), state, actions)
        kind = jnp.where(info.truncated, 3, jnp.where(reward[:, 0] < -0.5, 1, jnp.where(reward[:, 0] > 0.5, 0, 2)))
        outcome = jnp.where(alive & done, kind, outcome)
        return (state, obs, alive & ~done, outcome, length + alive, kept), None

    init = (state, obs, jnp.ones(n, bool), jnp.full(n, -1), jnp.zeros(n, jnp.int32), jnp.zeros(n, jnp.int32))
    run = jax.jit(lambda c, k: jax.lax.scan(one, c, jax.random.split(k, env.max_steps))[0])
    _, _, _, outcome, length, kept = jax.device_get(run(init, key))
    conceded = outcome == 1
    k = int(conceded.sum())
    return {"policy": name or policy, "episodes": n, "conceded": k / n, "conceded_ci": list(wilson(k, n)),
            "keeping": float(kept.sum() / length.sum()),
            "cleared": float((outcome == 2).mean()), "timeout": float((outcome == 3).mean()),
            "normalised_return": 1 - k / n, "team_return": -2 * k / n, "mean_length": float(length.mean()),
            "conceded_within": {str(t): float((conceded & (length <= t)).mean()) for t in EARLY}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--json", type=Path, default=None, help="also write the rows to this file")
    parser.add_argument("--zoo", type=Path, default=None, help="a zoo whose football-defence teams play too")
    args = parser.parse_args()
    env = make_env(env_config("football-defence"))
    rows = [episodes(env, policy, args.episodes, args.seed) for policy in POLICIES]
    if args.zoo is not None:
        from medoe.api import load_team
        for team in sorted((args.zoo / "football-defence").iterdir()):
            if (team / "team.json").exists():
                policy = load_team(args.zoo, f"football-defence/{team.name}")
                if policy.config.env != env.cfg:      # the same episodes only on the same drill
                    raise SystemExit(f"--zoo: {team.name} was trained on another football-defence config "
                                     f"({policy.config.env}); expected the preset's ({env.cfg})")
                rows.append(episodes(env, policy, args.episodes, args.seed, name=team.name))
    print(f"football-defence, {args.episodes} episodes per policy, seed {args.seed}")
    print(f"{'policy':20s}{'conceded [95% CI]':>24s}{'cleared':>9s}{'timeout':>9s}{'normalised':>12s}"
          f"{'team':>8s}{'length':>8s}{'keeping':>9s}  conceded within " + ", ".join(f"{t}" for t in EARLY)
          + " steps")
    for r in rows:
        lo, hi = r["conceded_ci"]
        early = ", ".join(f"{r['conceded_within'][str(t)]:.3f}" for t in EARLY)
        print(f"{r['policy']:20s}{r['conceded']:>9.3f} [{lo:.3f}, {hi:.3f}]{r['cleared']:>9.3f}"
              f"{r['timeout']:>9.3f}{r['normalised_return']:>12.3f}{r['team_return']:>8.3f}{r['mean_length']:>8.0f}"
              f"{r['keeping']:>9.3f}  {early}")
    if args.json is not None:
        args.json.write_text(json.dumps({"episodes": args.episodes, "seed": args.seed, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
