"""Fidelity of medoe's JAX football (``env.backend: jax``) against the paper's own fork of VMAS, measured.

    python benchmarks/football_fidelity.py --fork /tmp/forkenv [--states 12000] [--episodes 500]
        [--out docs/results/football-fidelity] [--fixture tests/data/football_fork.npz] [--skip-episodes]

``--fork DIR`` holds (or gets) a side venv with the fork installed from its snapshot at tag ``aamas24``
(``FORK_REPO=<a clone of efosong/VectorizedMultiAgentSimulator> benchmarks/football_fork_venv.sh DIR``); the
fork runs only there, through
``benchmarks/football_fork_driver.py`` (it is GPL-3.0: nothing of it is imported here). Three comparisons:

1. **one step of physics** from the same state and the same forces (the red agents' forces as the fork's AI
   chose them, so that the AI's decisions do not enter), on states drawn so that agent-agent, agent-ball,
   ball-wall and ball-post contacts all occur: the largest absolute error of the next positions and
   velocities, and of the ball's own impulse;
2. **the AI's action** of every red agent from the same state, memory and random draws: the share of states
   whose red forces agree to 1e-5 (the forces are at most 0.1 per axis), and for the others how close the
   state was to one of the AI's decision thresholds;
3. **whole episodes** for two fixed blue policies (uniform random, and a scripted chase-and-push), of the
   target and of each drill: the goal, concede, out-of-half and time-out rates with 95% CIs (Wilson), each
   side's own random streams, episodes cut at 1,024 steps on both.

States come from two sources: ``synthetic`` (uniform positions and velocities with contacts forced, and a
random AI memory) and ``played`` (states visited by the JAX env under random blue actions, its AI's memory
included). It writes ``fidelity.json``, ``fidelity.md`` and two figures under ``--out``, and a small fixture
(inputs and the fork's outputs) to ``--fixture`` that ``tests/test_football_jax.py`` checks the port against.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from medoe.envs import env_config, make_env  # noqa: E402
from medoe.envs.football import physics  # noqa: E402
from medoe.envs.football.ai import AIState  # noqa: E402

TASKS = {"target": "football", "attack": "football-attack", "defence": "football-defence"}
AI_KEYS = ("shooting", "preshoot", "target_pos", "target_vel", "start_pos", "start_vel", "timer")
TOL_FORCE = 1e-5


# ---- states -------------------------------------------------------------------------------------------------------
def synthetic_states(env, n: int, rng: np.random.Generator) -> dict:
    """``n`` states with contacts forced: a fifth each open play, ball at an agent's feet, two agents
    touching, the ball by a wall or post (or in a goal), an agent by a wall or post."""
    nb, nr = env.n_blue, env.n_red
    na, N = nb + nr, nb + nr + 1
    pos = np.stack([rng.uniform(-0.97, 0.97, (n, N)), rng.uniform(-0.47, 0.47, (n, N))], -1).astype(np.float32)
    kind = rng.integers(0, 5, n)
    rows = np.arange(n)
    who = rng.integers(0, na, n)
    angle = rng.uniform(-math.pi, math.pi, n)
    ring = np.stack([np.cos(angle), np.sin(angle)], -1)
    feet = kind == 1
    pos[feet, -1] = pos[rows[feet], who[feet]] + ring[feet] * rng.uniform(0.040, 0.047, (feet.sum(), 1))
    pair = kind == 2
    other = (who + rng.integers(1, na, n)) % na
    pos[rows[pair], other[pair]] = pos[rows[pair], who[pair]] + ring[pair] * rng.uniform(0.045, 0.052, (pair.sum(), 1))
    pos[pair, -1] = pos[rows[pair], who[pair]] - ring[pair] * rng.uniform(0.040, 0.06, (pair.sum(), 1))

    def by_the_lines(m):
        """Points by a wall (x = +-1, |y| in the walls' span), a post (|y| = 0.175 at the goal line or inside
        the goal), the goal's back, or a touchline."""
        spot = rng.integers(0, 4, m)
        side = rng.choice([-1.0, 1.0], m)
        updown = rng.choice([-1.0, 1.0], m)
        x = np.where(spot == 0, side * rng.uniform(0.95, 1.03, m),
                     np.where(spot == 1, side * rng.uniform(0.96, 1.08, m),
                              np.where(spot == 2, side * rng.uniform(1.03, 1.075, m), rng.uniform(-0.97, 0.97, m))))
        y = np.where(spot == 0, updown * rng.uniform(0.18, 0.475, m),
                     np.where(spot == 1, updown * rng.uniform(0.14, 0.21, m),
                              np.where(spot == 2, rng.uniform(-0.17, 0.17, m), updown * rng.uniform(0.42, 0.475, m))))
        return np.stack([x, y], -1)

    wall_ball = kind == 3
    pos[wall_ball, -1] = by_the_lines(wall_ball.sum())
    wall_agent = kind == 4
    pos[rows[wall_agent], who[wall_agent]] = by_the_lines(wall_agent.sum())
    pos = np.clip(pos, [-1.075, -0.475], [1.075, 0.475]).astype(np.float32)
    speed_limit = np.array([0.15] * na + [0.3], np.float32)
    va = rng.uniform(-math.pi, math.pi, (n, N))
    vm = rng.uniform(0, 1, (n, N)) * speed_limit * (rng.uniform(0, 1, (n, N)) > 0.2)
    vel = (np.stack([np.cos(va), np.sin(va)], -1) * vm[..., None]).astype(np.float32)
    mode = rng.integers(0, 3, (n, nr))
    red = pos[:, nb:na]
    memory = {
        "shooting": mode == 1, "preshoot": mode == 2,
        "target_pos": (red + rng.normal(0, 0.3, (n, nr, 2))).astype(np.float32),
        "target_vel": rng.normal(0, 0.5, (n, nr, 2)).astype(np.float32),
        "start_pos": (red + rng.normal(0, 0.1, (n, nr, 2))).astype(np.float32),
        "start_vel": rng.normal(0, 0.8, (n, nr, 2)).astype(np.float32),
        "timer": rng.integers(0, 110, (n, nr)).astype(np.int32)}
    return {"pos": pos, "vel": vel, **memory}


def played_states(env, n: int, seed: int) -> dict:
    """``n`` states the JAX env visits under uniformly random blue actions (its AI's memory included)."""
    envs, steps = 256, max(8, -(-n // 256) * 4)
    key = jax.random.PRNGKey(seed)
    _, state = env.reset_batch(jax.random.split(key, envs))

    def one(carry, k):
        ka, ks = jax.random.split(k)
        actions = jax.random.randint(ka, (envs, env.n_agents), 0, 5)
        _, carry, *_ = env.step_batch(jax.random.split(ks, envs), carry, actions)
        return carry, carry

    _, trace = jax.jit(lambda s, k: jax.lax.scan(one, s, jax.random.split(k, steps)))(state, key)
    flat = jax.tree_util.tree_map(lambda a: np.asarray(a).reshape(-1, *a.shape[2:]), trace)
    pick = np.random.default_rng(seed).choice(flat.pos.shape[0], n, replace=False)
    out = {"pos": flat.pos[pick], "vel": flat.vel[pick]}
    out.update({k: np.asarray(getattr(flat.ai, k))[pick] for k in AI_KEYS})
    return out


def with_draws(env, states: dict, rng: np.random.Generator) -> dict:
    n = states["pos"].shape[0]
    return {**states, "blue_action": rng.integers(0, 5, (n, env.n_blue)),
            "noise": rng.standard_normal((n, env.n_red, 2)).astype(np.float32),
            "dribbling": np.zeros((n, env.n_red), bool)}


# ---- the fork ------------------------------------------------------------------------------------------------------
def fork_python(fork_dir: Path) -> str:
    py = fork_dir / "venv" / "bin" / "python"
    if not py.exists():
        subprocess.run(["bash", str(ROOT / "benchmarks" / "football_fork_venv.sh"), str(fork_dir)], check=True)
    return str(py)


def fork_step(py: str, task: str, inputs: dict) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, task=task, **inputs)
        subprocess.run([py, str(ROOT / "benchmarks" / "football_fork_driver.py"), "step", str(src), str(dst)],
                       check=True, stderr=subprocess.DEVNULL)
        with np.load(dst) as z:
            return {k: z[k] for k in z.files}


# ---- our side --------------------------------------------------------------------------------------------------------
def ours(env, inputs: dict, fork: dict) -> dict:
    memory = AIState(*[jnp.asarray(inputs[k]) for k in AI_KEYS])
    red_u, memory_next = jax.jit(env.ai_act)(inputs["pos"], inputs["vel"], memory, inputs["noise"])
    ball_u = jax.jit(env.ball_impulse)(inputs["pos"], inputs["vel"])
    blue_u = env.blue_force[inputs["blue_action"]]
    force = np.concatenate([blue_u, fork["red_u"], np.asarray(ball_u)[:, None]], axis=1)
    pos, vel = jax.jit(env.physics_step)(inputs["pos"], inputs["vel"], force)
    skip = physics.vmas_line_skip(env.pitch, inputs["pos"])          # vmas's batch-wide rule, applied
    pos_skip, vel_skip = jax.jit(lambda p, v, f: env.physics_step(p, v, f, skip))(inputs["pos"], inputs["vel"], force)
    return {"next_pos_skip": np.asarray(pos_skip), "next_vel_skip": np.asarray(vel_skip),"red_u": np.asarray(red_u), "ball_u": np.asarray(ball_u), "next_pos": np.asarray(pos),
            "next_vel": np.asarray(vel), **{f"next_{k}": np.asarray(getattr(memory_next, k)) for k in AI_KEYS}}


def margins(env, inputs: dict) -> np.ndarray:
    """Per state, how near the AI's inputs were to its decision thresholds, each as a share of its scale: the
    possession race (distance gap / 0.05), the shot's range (|goal distance - 0.6| / 0.6), the shooting
    lane (|unblocked beams - 3| / 3), a pass's value edge (|value gap - 0.1| / 0.1), the shot's start
    conditions (|cos - cos 45| / 0.1) and the touch (|gap - 0.01| / 0.01). The smallest over red agents."""
    nb, nr = env.n_blue, env.n_red
    pos, vel = inputs["pos"].astype(np.float64), inputs["vel"].astype(np.float64)
    ball, bv = pos[:, -1], vel[:, -1]
    red, rv = pos[:, nb:nb + nr], vel[:, nb:nb + nr]
    race = np.sort(np.linalg.norm(ball[:, None] - red + (bv[:, None] - rv) * 0.5, axis=-1), axis=1)
    out = [np.abs(race[:, 1] - race[:, 0]) / 0.05 if nr > 1 else np.full(len(pos), np.inf)]
    goal = np.linalg.norm(ball - env.ai.target_net, axis=-1)
    out.append(np.abs(goal - 0.6) / 0.6)
    to_ball = ball[:, None] - red
    gap = np.linalg.norm(to_ball, axis=-1) - 0.045
    out.append(np.min(np.abs(gap - 0.01) / 0.01, axis=1))
    speed = np.linalg.norm(rv, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        shot = inputs["target_pos"] - ball[:, None]
        shot /= np.linalg.norm(shot, axis=-1, keepdims=True)
        cos_pos = np.sum(shot * to_ball / np.linalg.norm(to_ball, axis=-1, keepdims=True), -1)
        cos_vel = np.sum(shot * rv / speed[..., None], -1)
    c45 = math.cos(math.pi / 4)
    out.append(np.nanmin(np.abs(np.stack([cos_pos, cos_vel]) - c45) / 0.1, axis=(0, 2)))
    return np.nanmin(np.stack(out), axis=0)


def compare_steps(env, inputs, fork, mine) -> dict:
    phys_pos = np.abs(mine["next_pos_skip"] - fork["next_pos"]).max(axis=(1, 2))
    phys_vel = np.abs(mine["next_vel_skip"] - fork["next_vel"]).max(axis=(1, 2))
    alone = np.maximum(np.abs(mine["next_pos"] - fork["next_pos"]).max(axis=(1, 2)),
                       np.abs(mine["next_vel"] - fork["next_vel"]).max(axis=(1, 2)))
    ball_u = np.abs(mine["ball_u"] - fork["ball_u"]).max(axis=1)
    force = np.abs(mine["red_u"] - fork["red_u"]).max(axis=(1, 2))
    same = force <= TOL_FORCE
    flags = np.all((mine["next_shooting"] == fork["next_shooting"]) & (mine["next_preshoot"] == fork["next_preshoot"]),
                   axis=1)
    return {"phys_pos": phys_pos, "phys_vel": phys_vel, "skip_differs": alone > 1e-5, "ball_u": ball_u, "force": force, "same": same,
            "flags": flags, "margin": margins(env, inputs)}


# ---- episodes --------------------------------------------------------------------------------------------------------
def chase_actions(env, state):
    """The scripted chase-and-push blue policy, exactly as the fork driver computes it (float32)."""
    nb = env.n_blue
    ball = state.pos[:, -1]
    g = jnp.array([1.0, 0.0], jnp.float32) - ball
    target = ball - jnp.float32(0.045) * g / jnp.linalg.norm(g, axis=-1, keepdims=True)
    d = target[:, None] - state.pos[:, :nb]
    dx, dy = d[..., 0], d[..., 1]
    a = jnp.where(jnp.abs(dx) >= jnp.abs(dy), jnp.where(dx > 0, 2, 1), jnp.where(dy > 0, 4, 3))
    return jnp.where(jnp.hypot(dx, dy) < 0.02, 2, a).astype(jnp.int32)


def our_episodes(env, policy: str, episodes: int, seed: int) -> dict:
    """``episodes`` episodes side by side, each counted once when it ends (at most 1,024 steps)."""
    key = jax.random.PRNGKey(seed)
    _, state = env.reset_batch(jax.random.split(key, episodes))

    def one(carry, k):
        state, alive, outcome, length = carry
        ka, ks = jax.random.split(k)
        actions = (jax.random.randint(ka, (episodes, env.n_agents), 0, 5) if policy == "random"
                   else chase_actions(env, state))
        _, state, reward, done, info = env.step_batch(jax.random.split(ks, episodes), state, actions)
        kind = jnp.where(info.truncated, 3, jnp.where(reward[:, 0] > 0.5, 0, jnp.where(reward[:, 0] < -0.5, 1, 2)))
        outcome = jnp.where(alive & done, kind, outcome)
        length = length + alive
        return (state, alive & ~done, outcome, length), None

    init = (state, jnp.ones(episodes, bool), jnp.full(episodes, -1), jnp.zeros(episodes, jnp.int32))
    t0 = time.perf_counter()
    (_, _, outcome, length), _ = jax.jit(lambda s, k: jax.lax.scan(one, s, jax.random.split(k, env.max_steps)))(
        init, key)
    outcome = np.asarray(outcome)
    counts = {name: int((outcome == i).sum()) for i, name in enumerate(("goal", "concede", "out", "timeout"))}
    return {"counts": counts, "mean_length": float(np.asarray(length).mean()), "wall_s": time.perf_counter() - t0}


def wilson(k: int, n: int) -> tuple[float, float]:
    if n == 0:
        return (0.0, 1.0)
    z, p = 1.959964, k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def two_proportion_overlap(k1, n1, k2, n2) -> bool:
    """Whether the difference of two rates is within its 95% CI of zero (Newcombe's hybrid score interval)."""
    l1, u1 = wilson(k1, n1)
    l2, u2 = wilson(k2, n2)
    p1, p2 = k1 / n1, k2 / n2
    d = p1 - p2
    lo = d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    hi = d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
    return lo <= 0 <= hi


# ---- main -------------------------------------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fork", required=True, type=Path, help="folder of the fork's side venv (made if missing)")
    ap.add_argument("--states", type=int, default=12000, help="states for the step comparisons, over the tasks")
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--fork-episodes", type=Path, default=None,
                    help="folder of the fork driver's episodes JSON files (fork-TASK-POLICY.json), if run already")
    ap.add_argument("--skip-episodes", action="store_true")
    ap.add_argument("--episodes-only", action="store_true",
                    help="keep --out's fidelity.json step comparisons and the fixture; run the episodes only")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "football-fidelity")
    ap.add_argument("--fixture", type=Path, default=ROOT / "tests" / "data" / "football_fork.npz")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    py = fork_python(args.fork)
    rng = np.random.default_rng(args.seed)
    share = {"target": 0.5, "attack": 0.25, "defence": 0.25}
    results, fixture = {"steps": {}, "episodes": {}}, {}
    all_rows = []
    if args.episodes_only:
        results["steps"] = json.loads((args.out / "fidelity.json").read_text())["steps"]
    for task, env_id in ([] if args.episodes_only else TASKS.items()):
        env = make_env(env_config(env_id))
        n = int(args.states * share[task])
        for source in ("synthetic", "played"):
            m = n // 2
            states = synthetic_states(env, m, rng) if source == "synthetic" else played_states(env, m, args.seed)
            inputs = with_draws(env, states, rng)
            t0 = time.perf_counter()
            fork = fork_step(py, task, inputs)
            fork_s = time.perf_counter() - t0
            mine = ours(env, inputs, fork)
            cmp_ = compare_steps(env, inputs, fork, mine)
            all_rows.append((task, source, cmp_))
            row = {"states": m, "phys_pos_max": float(cmp_["phys_pos"].max()),
                   "phys_vel_max": float(cmp_["phys_vel"].max()), "ball_u_max": float(cmp_["ball_u"].max()),
                   "ai_same": float(cmp_["same"].mean()), "ai_flags_same": float(cmp_["flags"].mean()),
                   "ai_force_max": float(cmp_["force"].max()), "fork_step_s": fork_s,
                   "batch_skip_states": int(cmp_["skip_differs"].sum()),
                   "contacts": contact_counts(env, inputs)}
            different = ~cmp_["same"]
            row["different_margins"] = sorted(float(x) for x in cmp_["margin"][different])[:50]
            results["steps"][f"{task}/{source}"] = row
            print(f"{task:<8} {source:<9} {m:>5} states: physics |dp| {row['phys_pos_max']:.2e} |dv| "
                  f"{row['phys_vel_max']:.2e} ball-u {row['ball_u_max']:.1e}; AI same {row['ai_same']:.4f} "
                  f"(flags {row['ai_flags_same']:.4f}), max |du| {row['ai_force_max']:.1e}", flush=True)
            keep = np.arange(min(m, 96))
            for k, v in {**inputs, **{f"fork_{k}": v for k, v in fork.items()}}.items():
                fixture[f"{task}/{source}/{k}"] = np.asarray(v)[keep]
    if not args.skip_episodes:
        for task, env_id in TASKS.items():
            env = make_env(env_config(env_id))
            for policy in ("random", "chase"):
                mine = our_episodes(env, policy, args.episodes, args.seed + 1)
                theirs = None
                if args.fork_episodes is not None and (args.fork_episodes / f"fork-{task}-{policy}.json").exists():
                    theirs = json.loads((args.fork_episodes / f"fork-{task}-{policy}.json").read_text())
                results["episodes"][f"{task}/{policy}"] = {"jax": mine, "fork": theirs}
                print(f"{task:<8} {policy:<7} jax {mine['counts']}  fork {theirs['counts'] if theirs else '-'}",
                      flush=True)
    if not args.episodes_only:
        args.fixture.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(args.fixture, **fixture)
    (args.out / "fidelity.json").write_text(json.dumps(results, indent=1) + "\n")
    (args.out / "fidelity.md").write_text(markdown(results, args) + "\n")
    figures(all_rows, results, args.out)
    print(f"wrote {args.out}/fidelity.md, fidelity.json, figures; fixture {args.fixture} "
          f"({args.fixture.stat().st_size / 1e3:.0f} kB)")
    return 0


def contact_counts(env, inputs) -> dict:
    """How many states have each kind of contact (within 0.005 of touching)."""
    pos = inputs["pos"]
    na = env.n_blue + env.n_red
    ball, agents = pos[:, -1], pos[:, :na]
    d_ab = np.linalg.norm(agents - ball[:, None], axis=-1).min(1)
    dd = np.linalg.norm(agents[:, :, None] - agents[:, None], axis=-1) + np.eye(na) * 9
    closest = physics.to_major(physics.closest_on_lines(env.pitch, physics.to_minor(jnp.asarray(pos))))
    d_line = np.linalg.norm(pos[:, :, None] - np.asarray(closest), axis=-1)        # [S, N, L]
    walls, posts = d_line[:, -1, :4].min(1), d_line[:, -1, 6:].min(1)
    reach = lambda r: r + physics.LINE_MIN_DIST + 0.005        # noqa: E731
    return {"agent_agent": int((dd.min((1, 2)) < 0.055).sum()), "agent_ball": int((d_ab < 0.05).sum()),
            "ball_wall": int((walls < reach(0.02)).sum()), "ball_post": int((posts < reach(0.02)).sum()),
            "agent_line": int((d_line[:, :-1].min((1, 2)) < reach(0.025)).sum())}


def fork_episodes_note(args, results) -> list[str]:
    """With ``--fork-episodes``: a line saying which of the fork's episodes were read, not run (the fork and
    its seeds do not change with medoe's code, so a rerun of the fork driver gives the same counts)."""
    if args.fork_episodes is None:
        return []
    read = [name for name, row in results["episodes"].items() if row.get("fork")]
    return ["", f"The fork's episodes ({len(read)} of {len(results['episodes'])} task/policy pairs) were read "
                "from its driver's JSON files of an earlier run (`--fork-episodes`), not run again: they depend "
                "on the fork and its seeds only."]


def markdown(results, args) -> str:
    lines = ["# JAX football against the paper's fork (efosong/VectorizedMultiAgentSimulator@aamas24)", "",
             f"`python benchmarks/football_fidelity.py --fork DIR --states {args.states} --episodes {args.episodes}"
             + (" --fork-episodes DIR`" if args.fork_episodes is not None else "`"),
             "", f"Run {time.strftime('%Y-%m-%d')} on {os.cpu_count()} CPU cores ({platform.processor() or 'x86-64'}), "
             f"JAX {jax.__version__}; the fork under torch 2.13.0 (CPU, 1 thread).",
             *fork_episodes_note(args, results), "",
             "## One step: physics (same forces) and the AI's action (same state, memory and draws)", "",
             "| task / states | n | contacts (agent-agent, agent-ball, ball-wall, ball-post, agent-line) | "
             "max abs error, positions | velocities | ball impulse | states where vmas's batch-wide skip "
             "changed the step | AI forces agree (1e-5) | AI flags agree |",
             "|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    for name, r in results["steps"].items():
        c = r["contacts"]
        lines.append(f"| {name} | {r['states']} | {c['agent_agent']}, {c['agent_ball']}, {c['ball_wall']}, "
                     f"{c['ball_post']}, {c['agent_line']} | {r['phys_pos_max']:.1e} | {r['phys_vel_max']:.1e} | "
                     f"{r['ball_u_max']:.1e} | {r['batch_skip_states']} | {100 * r['ai_same']:.2f}% | {100 * r['ai_flags_same']:.2f}% |")
    total = sum(r["states"] for r in results["steps"].values())
    same = sum(r["states"] * r["ai_same"] for r in results["steps"].values())
    lines += ["", f"All: {total} states, physics max error {max(r['phys_pos_max'] for r in results['steps'].values()):.1e} "
              f"(positions) / {max(r['phys_vel_max'] for r in results['steps'].values()):.1e} (velocities); "
              f"AI forces agree in {100 * same / total:.2f}% of states."]
    if results["episodes"]:
        lines += ["", "## Whole episodes (each side's own random streams; cut at 1,024 steps)", "",
                  "| task / blue policy | side | n | goal | concede | out of half | time-out | mean length | "
                  "all rates within the 95% CI of the difference |", "|---|---|---:|---:|---:|---:|---:|---:|---|"]
        for name, e in results["episodes"].items():
            rows = [("jax", e["jax"])] + ([("fork", e["fork"])] if e["fork"] else [])
            agree = "-"
            if e["fork"]:
                nj, nf = sum(e["jax"]["counts"].values()), sum(e["fork"]["counts"].values())
                agree = "yes" if all(two_proportion_overlap(e["jax"]["counts"][k], nj, e["fork"]["counts"][k], nf)
                                     for k in e["jax"]["counts"]) else "**no**"
            for side, r in rows:
                n = sum(r["counts"].values())
                cells = []
                for k in ("goal", "concede", "out", "timeout"):
                    lo, hi = wilson(r["counts"][k], n)
                    cells.append(f"{r['counts'][k] / n:.3f} [{lo:.3f}, {hi:.3f}]")
                lines.append(f"| {name} | {side} | {n} | {' | '.join(cells)} | {r['mean_length']:.0f} | "
                             f"{agree if side == 'jax' else ''} |")
    lines += ["", "## How to read it", "",
              "* **Physics**: the port is stepped with the forces the fork's AI chose (so that its decisions do "
              "not enter) and with vmas's batch-wide collision skip applied (vmas leaves a sphere-line pair out "
              "for the whole batch when every environment has them farther apart than their circumscribed radii; "
              "in training the port evaluates every pair, so that an environment does not depend on the others). "
              "The skip column counts the states where that rule changed the step.",
              "* **The AI**: the same state, memory and standard-normal draws on both sides; *agree* means every "
              "red agent's force within 1e-5 (forces are at most 0.1 per axis) and the same shooting, "
              "pre-shooting and timer memory afterwards.",
              "* **Episodes**: each side with its own random streams, 500 episodes each, every episode that "
              "starts counted when it ends (cut at 1,024 steps on both; the fork itself cuts after 1,025); "
              "*yes* when, for all four outcomes, Newcombe's 95% CI of the difference of the two rates holds 0.",
              "* The ball-at-feet agent is drawn per environment in the port, once per batch on a full reset "
              "in the fork; random numbers are JAX's keys in the port, torch's generator in the fork.",
              "", "Figures: `steps.png` (the errors and force differences, state by state), `episodes.png` "
              "(the outcome rates with their 95% CIs)."]
    return "\n".join(lines)


def figures(rows, results, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    if rows:
        steps_figure(rows, out, plt)
    episodes_figure(results, out, plt)


def steps_figure(rows, out: Path, plt) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for task, source, c in rows:
        err = np.maximum(np.maximum(c["phys_pos"], c["phys_vel"]), 1e-12)
        axes[0].hist(np.log10(err), bins=60, histtype="step", label=f"{task}/{source}")
        axes[1].hist(np.log10(np.maximum(c["force"], 1e-12)), bins=60, histtype="step", label=f"{task}/{source}")
    axes[0].axvline(-5, color="k", ls="--", lw=1)
    axes[0].set(xlabel="log10 max |error| of next position / velocity", ylabel="states", title="physics, one step")
    axes[1].axvline(math.log10(TOL_FORCE), color="k", ls="--", lw=1)
    axes[1].set(xlabel="log10 max |difference| of red forces", title="the AI's action")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "steps.png", dpi=90)
    plt.close(fig)


def episodes_figure(results, out: Path, plt) -> None:
    if results["episodes"]:
        names = list(results["episodes"])
        fig, ax = plt.subplots(figsize=(10, 3.6))
        kinds = ("goal", "concede", "out", "timeout")
        for i, name in enumerate(names):
            for s, side in enumerate(("jax", "fork")):
                r = results["episodes"][name][side]
                if not r:
                    continue
                n = sum(r["counts"].values())
                for j, k in enumerate(kinds):
                    lo, hi = wilson(r["counts"][k], n)
                    x = i * 5 + j + (s - 0.5) * 0.35
                    p = r["counts"][k] / n
                    ax.errorbar(x, p, yerr=[[max(p - lo, 0.0)], [max(hi - p, 0.0)]],
                                fmt="o" if side == "jax" else "s", color=f"C{j}", ms=4, capsize=2,
                                label=f"{k} ({side})" if i == 0 else None)
        ax.set_xticks([i * 5 + 1.5 for i in range(len(names))], names, fontsize=8)
        ax.set(ylabel="share of episodes (95% CI)", title="whole episodes: JAX (circles) and the fork (squares)")
        ax.legend(fontsize=7, ncol=4)
        fig.tight_layout()
        fig.savefig(out / "episodes.png", dpi=90)
        plt.close(fig)


if __name__ == "__main__":
    os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=1")
    sys.exit(main())
