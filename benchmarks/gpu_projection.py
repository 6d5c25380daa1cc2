"""A projection, without a GPU, of the paper's Overcooked and football studies on one GPU: every population's
useful dense-layer arithmetic (``medoe.studies.flops``; QMIX counted the same way below) against a given matmul rate,
and the number of updates that must run one after another (each update depends on the last: a floor that no
amount of FLOP/s removes).

    python benchmarks/gpu_projection.py [--tflops 399] [--update-ms 1.0]

Default rate: 399 TFLOP/s, half the 798 TFLOP/s of bf16 an H100 of the borrowed kind measured (device tool,
KINDS.md: 8192^3 on random data); half, because on Hopper TF32 (JAX's default for float32 products) has half
bf16's tensor-core rate. That is the rate of a large square product: the learners' products are small
([512 x 21] @ [21 x 256] per agent and run), so the real rate is lower, and this is a lower bound on the time.
``--update-ms`` is an assumed time of one update of a population (rollout and epochs, whatever its size, while
the GPU is not saturated): the sequential floor is updates x that. Everything printed is a projection, not a
measurement: ``benchmarks/gpu_check.sh`` measures both on a GPU.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def qmix_flops_per_env_step(algo_cfg, env) -> float:
    """Dense-layer FLOP per env step of QMIX: acting (one agent forward per agent and step) and
    ``train_steps`` gradient steps per update, each on ``batch_episodes`` episodes of ``n_steps`` steps per agent
    (online forward and backward: 3 forwards; target forward: 1). The mixer (hypernetworks) is left out."""
    from medoe.studies.flops import dense_flops, mlp_sizes
    f = dense_flops(mlp_sizes(algo_cfg.agent, env.obs_dim, env.n_actions))
    steps = algo_cfg.n_envs * algo_cfg.n_steps
    learn = algo_cfg.train_steps * algo_cfg.batch_episodes * algo_cfg.n_steps * env.n_agents * 4 * f
    return (steps * env.n_agents * f + learn) / steps


def populations(env_name: str):
    """(curriculum, stage line, task config, runs) of every population of the paper study of ``env_name``."""
    from medoe.studies.bench import _config_path
    from medoe.curriculum import load_curriculum
    from medoe.studies.reproduce import describe, plan
    out = []
    for i, (name, overrides) in enumerate(plan(env_name, "paper")):
        cfg, base = load_curriculum(_config_path(f"{env_name}/curriculum.yaml"), overrides)
        items: list = []
        text, _, _ = describe(cfg, base, sources_reused=i > 0, items=items)
        lines = text.split("\n")
        out += [(name, lines[index].strip(), tcfg, n) for index, tcfg, n, _ in items]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tflops", type=float, default=399.0)
    parser.add_argument("--update-ms", type=float, default=1.0)
    parser.add_argument("--sim-tflops", type=float, default=33.5, help="football's simulator: float32 rate outside "
                        "the tensor cores (half an H100 SXM's 67 TFLOP/s: its products are elementwise)")
    parser.add_argument("--hbm-tbps", type=float, default=3.35, help="football's simulator: memory bandwidth "
                        "(an H100 SXM's HBM3)")
    args = parser.parse_args()
    from medoe.envs import make_env
    from medoe.studies.estimate import fmt_duration
    from medoe.studies.flops import ppo_flops_per_update
    rate = args.tflops * 1e12
    for env_name in ("overcooked", "football"):
        total_flop = total_floor = total = 0.0
        print(f"\n{env_name} (paper budget), at {args.tflops:g} TFLOP/s and {args.update_ms:g} ms per update "
              f"[projection]")
        print(f"  {'population':<60} {'MFLOP/step':>10} {'PFLOP':>8} {'FLOP-bound':>12} {'updates':>9} "
              f"{'floor':>12}")
        for cur, line, tcfg, runs in populations(env_name):
            env = make_env(tcfg.env)
            if tcfg.algo.name == "qmix":
                per_step = qmix_flops_per_env_step(tcfg.algo, env)
            else:
                per_step = ppo_flops_per_update(tcfg.algo, env)["flop_per_env_step"]
            flop = per_step * tcfg.total_steps * runs
            updates = math.ceil(tcfg.total_steps / (tcfg.algo.n_envs * tcfg.algo.n_steps))
            floor = updates * args.update_ms / 1e3
            total_flop, total_floor = total_flop + flop, total_floor + floor
            total += max(flop / rate, floor)
            label = f"{cur}: {line.split('  (')[0]}"[:60]
            print(f"  {label:<60} {per_step / 1e6:>10.1f} {flop / 1e15:>8.1f} {fmt_duration(flop / rate):>12} "
                  f"{updates:>9,} {fmt_duration(floor):>12}")
        print(f"  in all: {total_flop / 1e15:,.1f} PFLOP of dense layers: {fmt_duration(total_flop / rate)} at "
              f"{args.tflops:g} TFLOP/s; sequential floor {fmt_duration(total_floor)} (every population after "
              f"the other); projected (per population the larger of the two, summed): {fmt_duration(total)}")
        if env_name == "football":
            sim, env_steps = 0.0, 0
            for cur, line, tcfg, runs in populations(env_name):
                flop, moved = simulator_cost(tcfg.env)
                steps = tcfg.total_steps * runs
                env_steps += steps
                sim += steps * max(flop / (args.sim_tflops * 1e12), moved / (args.hbm_tbps * 1e12))
            whole = total + sim
            print(f"  the simulator (jax backend: the fork's physics and AI, compiled with the learner; XLA's own "
                  f"count of one step's work, per env: {flop:,.0f} FLOP, {moved:,.0f} bytes moved): "
                  f"{env_steps / 1e9:,.2f}B env steps at the larger of {args.sim_tflops:g} TFLOP/s (float32 "
                  f"outside the tensor cores) and {args.hbm_tbps:g} TB/s of memory traffic: {fmt_duration(sim)}")
            print(f"  football with its simulator: {fmt_duration(whole)}, so at least "
                  f"{max(1, math.ceil(whole / STUDY_STEP_S))} resumable step(s) of `bash benchmarks/gpu_study.sh "
                  f"football` ({STUDY_STEP_S} s each)")
    return 0


#: one step of ``benchmarks/gpu_study.sh`` (its default --limit-s)
STUDY_STEP_S = 570


def simulator_cost(env_cfg, n_envs: int = 1024) -> tuple[float, float]:
    """(FLOP, bytes accessed) per env step of the jax backend's step (physics, the AI, observations, reward),
    from XLA's cost analysis of ``n_envs`` vmapped steps compiled for this machine's backend: XLA's count, not a
    timing (the CPU's and the GPU's fusions differ, so the bytes are a rough guide)."""
    import jax
    from medoe.envs import make_env
    key = (env_cfg.id, n_envs)
    if key not in _SIM_COST:
        env = make_env(env_cfg)
        keys = jax.random.split(jax.random.PRNGKey(0), n_envs)
        _, state = jax.vmap(env.reset)(keys)
        actions = jax.numpy.zeros((n_envs, env.n_agents), jax.numpy.int32)
        step = jax.jit(jax.vmap(env.step)).lower(keys, state, actions).compile()
        cost = step.cost_analysis()
        cost = cost[0] if isinstance(cost, (list, tuple)) else cost
        _SIM_COST[key] = (float(cost.get("flops", 0.0)) / n_envs, float(cost.get("bytes accessed", 0.0)) / n_envs)
    return _SIM_COST[key]


_SIM_COST: dict = {}


if __name__ == "__main__":
    sys.exit(main())
