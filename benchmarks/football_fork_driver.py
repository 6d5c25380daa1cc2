"""Drives the football paper's own VMAS fork (efosong/VectorizedMultiAgentSimulator, tag aamas24) for the fidelity
check of medoe's JAX football against it. Runs with the side venv's python, never the project's (the fork is
GPL-3.0 and lives only there: this file imports and calls it, nothing more):

    bash benchmarks/football_fork_venv.sh /tmp/forkenv          # builds /tmp/forkenv/venv
    PY=/tmp/forkenv/venv/bin/python
    $PY benchmarks/football_fork_driver.py [--threads N] step IN.npz OUT.npz
    $PY benchmarks/football_fork_driver.py episodes --task attack --policy chase --episodes K --envs E \\
        --seed S [--max-steps 1024] OUT.json
    $PY benchmarks/football_fork_driver.py speed --task target --envs E --steps K [--seed S]

Entities are indexed in the world's order everywhere: blue agents, red agents, then the ball (N = nb + nr + 1).
Blue discrete actions: 0 no-op, 1 -x, 2 +x, 3 -y, 4 +y.

step: IN.npz holds task (str), pos/vel [S,N,2] float32, blue_action [S,nb] int, the red AI controller's state
(shooting, preshoot, dribbling [S,nr] bool; target_pos, target_vel, start_pos, start_vel [S,nr,2] float32; timer
[S,nr] int32) and noise [S,nr,2] float32, the normal draw that red agent k's check_better_positions takes this step.
OUT.npz holds red_u [S,nr,2] and ball_u [S,2] (action.u as the scripts set it, after u_multiplier), next_pos,
next_vel [S,N,2], next_<controller key> for each controller key above, reward [S] (blue agent 0's), done [S]
(terminated) and possession [S,nr] (agent_possession, computed from the state before the step).
NB: vmas World.collides() skips a pair of entities when, in *every* env of the batch, they are farther apart
than the sum of their circumscribed radii; that changes nothing physically, but callers should mix states (some
envs in contact) so a batch does not take a different code path than the JAX side expects.
"""

import argparse
import json
import math
import sys
import time

import numpy as np
import torch
import vmas

COMMON = dict(
    pitch_length=2, pitch_width=1, obs_mode="full", dense_reward_ratio=0, max_n_blue_agents=4, max_n_red_agents=4,
    ai_red_agents=True, ai_blue_agents=False,
    builtin_ai={"start_vel_mag": 1.5, "dribble_speed": 0.75, "initial_vel_dist_behind_target_frac": 0.3},
    ball_at_feet_max_rotation=math.pi / 4,
    # the fork's defaults, spelt out
    agent_size=0.025, ball_size=0.02, ball_mass=0.1, max_speed=0.15, ball_max_speed=0.3, u_multiplier=0.1,
    goal_size=0.35, goal_depth=0.1,
)
BACK = {"LB": [-0.7, 0.2, 0.1, 0.5], "RB": [-0.7, -0.2, 0.1, -0.5]}
FWD = {"LF": [-0.3, 0.2, 0.1, 0.3], "RF": [-0.3, -0.2, 0.1, -0.3]}
ADV = {"LF": [0.2, 0.2, 0.4, 0.3], "RF": [0.2, -0.2, 0.4, -0.3]}


def _red(boxes):
    return {"Red" + k: v for k, v in boxes.items()}


def _task(blue_pos, red_pos, ball_at_feet, restrict_half):
    return dict(n_blue_agents=len(blue_pos), blue_agent_names=list(blue_pos), blue_pos=blue_pos,
                n_red_agents=len(red_pos), red_agent_names=list(red_pos), red_pos=red_pos,
                ball_at_feet=ball_at_feet, restrict_half=restrict_half)


TASKS = {
    "target": _task({**BACK, **FWD}, _red({**BACK, **FWD}), False, False),
    "attack": _task(ADV, _red(BACK), "blue", "red"),
    "defence": _task(BACK, _red(ADV), "red", "blue"),
}
# IN/OUT key -> (where in the red controller, its key there)
CONTROLLER = {"shooting": ("actions", "shooting"), "preshoot": ("actions", "pre-shooting"),
              "dribbling": ("actions", "dribbling"), "target_pos": ("objectives", "target_pos"),
              "target_vel": ("objectives", "target_vel"), "start_pos": ("objectives", "start_pos"),
              "start_vel": ("objectives", "start_vel"), "timer": ("shooting_timer", None)}


def make_env(task, num_envs, seed):
    env = vmas.make_env("football", num_envs=num_envs, device="cpu", continuous_actions=False, max_steps=None,
                        seed=seed, **COMMON, **TASKS[task])
    sc = env.scenario
    names = [a.name for a in env.world.agents]
    assert names == TASKS[task]["blue_agent_names"] + TASKS[task]["red_agent_names"] + ["Ball"], names
    assert [a.name for a in env.agents] == TASKS[task]["blue_agent_names"], "policy agents are the blue team"
    assert sc.world.agents[-1] is sc.ball
    return env


def controller_slot(ctrl, agent, key):
    where, sub = CONTROLLER[key]
    table = getattr(ctrl, where)[agent]
    return table if sub is None else table[sub]


class _NoiseTorch:
    """Stands in for the name `torch` inside the football module: randn pops the given draws, in order (one per
    red agent per step, from AgentPolicy.check_better_positions); everything else is torch itself."""

    def __init__(self, draws):
        self.draws = list(draws)

    def randn(self, *size, **kw):
        assert self.draws, "the football AI drew more normals than the noise given"
        draw = self.draws.pop(0)
        assert tuple(size) == tuple(draw.shape), f"randn{size}, expected {tuple(draw.shape)}"
        return draw.clone().to(kw.get("device", "cpu"))

    def __getattr__(self, name):
        return getattr(torch, name)


def cmd_step(args):
    d = np.load(args.inp)
    task = str(d["task"])
    pos, vel = d["pos"].astype(np.float32), d["vel"].astype(np.float32)
    S, N, _ = pos.shape
    env = make_env(task, S, seed=0)
    env.reset()
    sc, world = env.scenario, env.world
    nb, nr = len(sc.blue_agents), len(sc.red_agents)
    assert N == nb + nr + 1 and d["blue_action"].shape == (S, nb), (pos.shape, d["blue_action"].shape)
    for i, ent in enumerate(world.agents):
        ent.set_pos(torch.from_numpy(pos[:, i].copy()), batch_index=None)
        ent.set_vel(torch.from_numpy(vel[:, i].copy()), batch_index=None)
        ent.set_rot(torch.zeros(S, 1), batch_index=None)
        ent.set_ang_vel(torch.zeros(S, 1), batch_index=None)
    ctrl = sc.red_controller
    for k, agent in enumerate(sc.red_agents):
        for key in CONTROLLER:
            slot = controller_slot(ctrl, agent, key)
            slot.copy_(torch.from_numpy(np.ascontiguousarray(d[key][:, k])).to(slot.dtype))
    env.steps[:] = 0
    noise = d["noise"].astype(np.float32)
    assert noise.shape == (S, nr, 2), noise.shape
    fake = _NoiseTorch(torch.from_numpy(noise[:, k].copy())[None] for k in range(nr))
    globs = type(sc).make_world.__globals__  # the football module's namespace (vmas loads it without a name)
    globs["torch"] = fake
    try:
        actions = [torch.from_numpy(d["blue_action"][:, j].astype(np.int64)) for j in range(nb)]
        _, rewards, terminated, _, _ = env.step(actions)
    finally:
        globs["torch"] = torch
    assert not fake.draws, f"{len(fake.draws)} noise draws left unused"
    out = {"red_u": torch.stack([a.action.u for a in sc.red_agents], 1), "ball_u": sc.ball.action.u,
           "next_pos": torch.stack([e.state.pos for e in world.agents], 1),
           "next_vel": torch.stack([e.state.vel for e in world.agents], 1),
           "reward": rewards[0], "done": terminated,
           "possession": torch.stack([ctrl.agent_possession[a] for a in sc.red_agents], 1)}
    for key in CONTROLLER:
        out["next_" + key] = torch.stack([controller_slot(ctrl, a, key) for a in sc.red_agents], 1)
    np.savez(args.out, **{k: v.detach().cpu().numpy() for k, v in out.items()})


GOAL = np.array([1.0, 0.0], np.float32)


def blue_policy(name, env, rng):
    sc = env.scenario
    nb = len(sc.blue_agents)
    if name == "random":
        return rng.integers(0, 5, size=(env.num_envs, nb))
    ball = sc.ball.state.pos.numpy().astype(np.float32)
    g = GOAL - ball
    with np.errstate(invalid="ignore", divide="ignore"):
        target = ball - np.float32(0.045) * g / np.linalg.norm(g, axis=-1, keepdims=True)
    acts = np.empty((env.num_envs, nb), np.int64)
    for j, agent in enumerate(sc.blue_agents):
        dx, dy = (target - agent.state.pos.numpy().astype(np.float32)).T
        a = np.where(np.abs(dx) >= np.abs(dy), np.where(dx > 0, 2, 1), np.where(dy > 0, 4, 3))
        acts[:, j] = np.where(np.hypot(dx, dy) < 0.02, 2, a)
    return acts


def _step_blue(env, acts):
    _, rewards, terminated, _, _ = env.step([torch.from_numpy(acts[:, j].copy()) for j in range(acts.shape[1])])
    return rewards[0].numpy(), terminated.numpy().copy()


def cmd_episodes(args):
    torch.manual_seed(args.seed)
    rng = np.random.Generator(np.random.PCG64(args.seed))
    env = make_env(args.task, args.envs, seed=args.seed)
    env.reset()
    E = args.envs
    length = np.zeros(E, np.int64)
    counts = {"goal": 0, "concede": 0, "out": 0, "timeout": 0}
    lengths, nonfinite, steps = [], 0, 0
    # every episode that starts is counted when it ends, however long it takes (taking the first K to end
    # would favour short episodes): an env starts a new episode only while fewer than K have started
    active = np.arange(E) < args.episodes
    started = int(active.sum())
    t0 = last = time.perf_counter()
    while len(lengths) < args.episodes:
        reward, term = _step_blue(env, blue_policy(args.policy, env, rng))
        steps += 1
        length += 1
        nonfinite += int((~np.isfinite(reward[active])).sum())
        for i in np.flatnonzero(active & (term | (length >= args.max_steps))):
            kind = ("goal" if reward[i] > 0.5 else "concede" if reward[i] < -0.5 else "out") if term[i] \
                else "timeout"
            counts[kind] += 1
            lengths.append(int(length[i]))
            env.reset_at(int(i), return_observations=False)
            length[i] = 0
            if started < args.episodes:
                started += 1
            else:
                active[i] = False
        if time.perf_counter() - last > 30:
            last = time.perf_counter()
            print(f"[{last - t0:.0f}s] {len(lengths)}/{args.episodes} episodes, {steps} steps, {counts}",
                  file=sys.stderr, flush=True)
    wall = time.perf_counter() - t0
    res = {"task": args.task, "policy": args.policy, "episodes": args.episodes, "envs": E, "seed": args.seed,
           "counts": counts, "mean_length": float(np.mean(lengths)), "wall_s": wall, "env_steps": steps * E,
           "env_steps_per_s": steps * E / wall}
    if nonfinite:
        res["nonfinite_rewards"] = nonfinite
    with open(args.out, "w") as f:
        json.dump(res, f, indent=1)
    print(f"{args.task} {args.policy} seed {args.seed}: {counts} mean length {res['mean_length']:.1f}, "
          f"{res['env_steps_per_s']:.0f} env-steps/s over {wall:.0f}s")


def cmd_speed(args):
    torch.manual_seed(args.seed)
    rng = np.random.Generator(np.random.PCG64(args.seed))
    env = make_env(args.task, args.envs, seed=args.seed)
    env.reset()
    wall = 0.0
    for _ in range(args.steps):
        acts = [torch.from_numpy(a.copy()) for a in blue_policy(args.policy, env, rng).T]
        t = time.perf_counter()
        _, _, terminated, _, _ = env.step(acts)
        for i in torch.nonzero(terminated).flatten().tolist():
            env.reset_at(i, return_observations=False)
        wall += time.perf_counter() - t
    print(json.dumps({"task": args.task, "envs": args.envs, "steps": args.steps, "wall_s": wall,
                      "env_steps_per_s": args.envs * args.steps / wall, "threads": torch.get_num_threads()}))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--threads", type=int, default=1, help="torch.set_num_threads (default 1)")
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("step", help="one env.step from a given state")
    s.add_argument("inp")
    s.add_argument("out")
    s.set_defaults(fn=cmd_step)
    for name, fn in (("episodes", cmd_episodes), ("speed", cmd_speed)):
        s = sub.add_parser(name)
        s.add_argument("--task", choices=sorted(TASKS), required=True)
        s.add_argument("--policy", choices=["random", "chase"], default="random")
        s.add_argument("--envs", type=int, required=True)
        s.add_argument("--seed", type=int, default=0)
        s.set_defaults(fn=fn)
        if name == "episodes":
            s.add_argument("--episodes", type=int, required=True)
            s.add_argument("--max-steps", type=int, default=1024)
            s.add_argument("out")
        else:
            s.add_argument("--steps", type=int, required=True)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    args.fn(args)


if __name__ == "__main__":
    main()
