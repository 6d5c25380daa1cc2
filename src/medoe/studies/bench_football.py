"""``medoe bench football``: the cost of our football layer against raw vmas, and host-loop training speed.

Environment speed, per task (the 2v2 drills and the 4v4 target) and number of environments: env-steps/s of

* **raw vmas**: vmas 1.5.2's own ``football`` scenario through ``vmas.make_env`` with the same numbers of
  agents, a 2 x 1 pitch, sparse reward, discrete actions from ``env.get_random_actions()``, finished
  environments reset with ``reset_at``, as a user of vmas would step it (its own 40/72-feature observations,
  2 physics substeps);
* **ours, substeps 2**: ``FootballVecEnv`` with uniformly random actions, auto-reset, and observations and
  global state built every step, at vmas's 2 substeps: the like-for-like cost of our layer;
* **ours**: the same at the config's default 1 substep (the fork's physics);
* **ours + DLPack**: the default, with the actions drawn in JAX and handed over, and the observations handed
  back, through DLPack: what the training loop does around the simulator.

Training speed: ``HostTrainer`` on the attack drill (2v2) with the paper's PPO settings (MLP [256, 256, 128],
n_steps 64, 8 epochs, full batch), P runs x E envs; env-steps/s over all runs of the rollouts and updates
(evaluation excluded), split into the rollout and the update.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from ..core.config import ConfigError

TASKS = {"football-attack": "2v2 attack drill", "football-defence": "2v2 defence drill", "football": "4v4 target"}


def _steps_for(num_envs: int, n_agents: int) -> int:
    return int(np.clip(6000 // max(num_envs, 1) * 8 // n_agents, 40, 200))


def raw_vmas_stepper(n_agents: int, num_envs: int, seed: int = 0):
    """One step of raw vmas football (random actions; finished environments reset with ``reset_at``)."""
    import torch
    import vmas
    env = vmas.make_env("football", num_envs=num_envs, device="cpu", continuous_actions=False, max_steps=1024,
                        seed=seed, n_blue_agents=n_agents, n_red_agents=n_agents, pitch_length=2.0,
                        pitch_width=1.0, dense_reward=False)
    env.reset()

    def step(t):
        _, _, done, _ = env.step(env.get_random_actions())
        if done.any():
            for i in torch.nonzero(done).flatten().tolist():
                env.reset_at(i)
    return step


def our_stepper(env_id: str, num_envs: int, substeps: int | None = None, dlpack: bool = False, seed: int = 0):
    """One step of our ``FootballVecEnv`` (random actions, auto-reset, observations and state every step)."""
    import torch
    from ..envs import env_config, make_env
    task = make_env(env_config(env_id, {} if substeps is None else {"substeps": substeps}))
    env = task.make_vec(num_envs, device="cpu", seed=seed)
    env.reset()
    n = task.n_agents
    if dlpack:
        import jax
        from ..envs.arrays import to_jax, to_torch
        draw = jax.jit(lambda k, t: jax.random.randint(jax.random.fold_in(k, t), (num_envs, n), 0, task.n_actions))
        key = jax.random.PRNGKey(seed)
        cpu = torch.device("cpu")

        def step(t):
            out = env.step(to_torch(draw(key, np.int32(t)), cpu))
            jax.block_until_ready((to_jax(out.obs), to_jax(out.state)))
        return step
    g = torch.Generator().manual_seed(seed)

    def step(t):
        env.step(torch.randint(0, task.n_actions, (num_envs, n), generator=g))
    return step


def _rate(step, num_envs: int, steps: int, offset: int) -> float:
    t0 = time.perf_counter()
    for t in range(steps):
        step(offset + t)
    return num_envs * steps / (time.perf_counter() - t0)


VARIANTS = ("raw_vmas", "ours_substeps2", "ours", "ours_dlpack")


def env_speed(sizes=(32, 256, 1024), tasks=tuple(TASKS), steps: int | None = None, repeats: int = 3) -> list[dict]:
    """Per (task, envs): the four variants timed in turn, ``repeats`` rounds of ``steps`` steps each (rounds
    interleave the variants, so a busy machine slows them alike); each rate is its best round, and the ratio
    is the median over rounds of ours at 2 substeps / raw vmas."""
    import torch
    torch.set_num_threads(1)
    print(f"VMAS football env-steps/s, random actions, auto-reset; torch {torch.__version__} on 1 CPU thread; "
          f"best of {repeats} interleaved rounds")
    print(f"{'task':<20} {'envs':>5} {'steps':>5} {'raw vmas':>10} {'ours sub2':>10} {'ours':>10} {'ours+DLPack':>12}"
          f" {'sub2/raw':>9}")
    rows = []
    from ..envs import env_config
    for env_id in tasks:
        n = len(env_config(env_id).agents)
        for e in sizes:
            k = steps or _steps_for(e, n)
            steppers = {"raw_vmas": raw_vmas_stepper(n, e), "ours_substeps2": our_stepper(env_id, e, substeps=2),
                        "ours": our_stepper(env_id, e), "ours_dlpack": our_stepper(env_id, e, dlpack=True)}
            for v in VARIANTS:          # warm up
                for t in range(5):
                    steppers[v](t)
            rates = {v: [] for v in VARIANTS}
            for r in range(repeats):
                for v in VARIANTS:
                    rates[v].append(_rate(steppers[v], e, k, 5 + r * k))
            best = {v: max(rates[v]) for v in VARIANTS}
            ratio = float(np.median([a / b for a, b in zip(rates["ours_substeps2"], rates["raw_vmas"])]))
            rows.append({"task": env_id, "envs": e, "steps": k, **best, "ratio_substeps2_to_raw": ratio,
                         "rounds": rates})
            print(f"{env_id:<20} {e:>5} {k:>5} {best['raw_vmas']:>10,.0f} {best['ours_substeps2']:>10,.0f} "
                  f"{best['ours']:>10,.0f} {best['ours_dlpack']:>12,.0f} {ratio:>9.2f}", flush=True)
    return rows


def training_speed(runs: int = 4, envs: int = 256, updates: int = 2, env_id: str = "football-attack",
                   overrides=(), out: str | None = None) -> dict:
    from ..train.trainers import HostTrainer
    from ..train.config import load_config
    config = Path(__file__).resolve().parents[3] / "configs" / "football" / \
        {"football-attack": "attack.yaml", "football-defence": "defence.yaml"}.get(env_id, "ippo.yaml")
    if not config.is_file():
        raise ConfigError(f"benchmark config {config} not found: run the benchmarks from a clone of the repository")
    n_steps = 64
    cfg = load_config(config, [f"seeds={runs}", f"algo.n_envs={envs}", f"total_steps={updates * n_steps * envs}",
                               "eval.period=0", "eval.at_start=false", "eval.episodes=1", "env.max_steps=1024",
                               "checkpoint.period=0", "log.progress=off", f"env.id={env_id}", *overrides])
    root = Path(out) if out else Path(tempfile.mkdtemp(prefix="medoe-bench-football-"))
    trainer = HostTrainer(cfg, root / f"P{runs}xE{envs}", progress="off")
    summary = trainer.run()
    t = summary.timing
    steps = summary.steps_per_run * runs
    row = {"task": env_id, "runs": runs, "envs_per_run": envs, "env_steps": steps, "compile_s": t["compile_s"],
           "rollout_s": t["rollout_s"], "update_s": t["update_s"], "env_steps_per_s": t["training_env_steps_per_s"],
           "rollout_env_steps_per_s": steps / t["rollout_s"], "overrides": list(overrides)}
    row["update_flop_per_s"] = update_flop_rate(trainer.cfg.algo, trainer.env, summary.steps_per_run, runs,
                                                t["update_s"])
    print(f"{env_id:<18} P={runs:<3} E={envs:<5} {steps:>9,} steps  rollout {t['rollout_s']:6.1f}s  update "
          f"{t['update_s']:6.1f}s  -> {row['env_steps_per_s']:>8,.0f} env-steps/s training "
          f"({row['rollout_env_steps_per_s']:,.0f} rollout only; compile {t['compile_s']:.0f}s) "
          f"{' '.join(overrides)}", flush=True)
    return row


def update_flop_rate(algo_cfg, env, steps_per_run: int, runs: int, update_s: float) -> float:
    """Useful dense-layer FLOP/s of the PPO updates alone (``flops.ppo_flops_per_update`` less the rollout's
    forward passes, which run in the rollout phase)."""
    from .flops import ppo_flops_per_update
    work = ppo_flops_per_update(algo_cfg, env)["flop_per_update"]
    update_work = work * 3 * algo_cfg.n_epochs / (1 + 3 * algo_cfg.n_epochs)
    updates = steps_per_run / (algo_cfg.n_envs * algo_cfg.n_steps)
    return update_work * updates * runs / update_s


def football(sizes=(32, 256, 1024), training: bool = True, out: str | None = None, quick: bool = False):
    rows = {"env": env_speed(sizes=(32, 256) if quick else sizes)}
    if training:
        print("\nHost-loop PPO training on the attack drill, paper settings (MLP [256, 256, 128], n_steps 64, "
              "8 epochs, full batch), evaluation excluded")
        rows["training"] = [training_speed(4, 256, 1 if quick else 2, out=out),
                            training_speed(4, 256, 1 if quick else 2, out=out,
                                           overrides=("algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]",
                                                      "algo.n_epochs=1"))]
        from .flops import matmul_rate
        large = matmul_rate(2048, 2048, 2048, inner=2)
        for row in rows["training"]:
            row["large_flop_per_s"] = large
            print(f"update phase, {' '.join(row['overrides']) or 'paper settings'}: "
                  f"{row['update_flop_per_s'] / 1e9:.1f} GFLOP/s useful = {row['update_flop_per_s'] / large:.1%} "
                  f"of this CPU's large-matmul rate ({large / 1e9:.0f} GFLOP/s, float32 2048^3, measured now)")
    return rows
