"""``medoe bench football``: the football backends side by side, in one run.

1. **Raw env-steps/s** of the 4v4 target with the AI playing, uniformly random blue actions and auto-reset,
   at each number of environments (``--envs``, default 1,024 and 4,096):

   * **jax**: the default backend (the fork in JAX), the whole loop compiled (``lax.scan`` of ``vmap``-ped
     steps), observations built every step;
   * **vmas 1.5.2**: the ``vmas`` backend as the host loop steps it (``FootballVecEnv``: vmas 1.5.2's own
     AI, observations and global state built every step, auto-reset), torch on 1 thread; only when the
     ``vmas`` extra is installed;
   * **fork**: the paper's fork itself (``--fork DIR``: a side venv made by
     ``benchmarks/football_fork_venv.sh``), through ``benchmarks/football_fork_driver.py speed``.

2. **Training env-steps/s** on the attack drill at P = 4 runs, MLP [64, 64], 2 epochs, 256 envs x 64 steps
   per update, ``--train-steps`` per run (default 1M), evaluation off: the compiled loop on the jax backend,
   and (``--host``) the host loop on the vmas backend, which was the only way before.

3. **The paper's learner** ([256, 256, 128], 8 epochs) on the attack drill at P = 4: env-steps/s, and its
   useful dense-layer FLOP/s as a share of this CPU's float32 matmul rate (2048^3, measured in the same run):
   over the whole training time, and over the time left once the environment's own share (its raw rate at
   P x 256 envs) is taken out.

4. **Compile time** of each 4-run population above.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import tempfile
import time
from pathlib import Path

from ..core.config import ConfigError

ROOT = Path(__file__).resolve().parents[3]


def jax_rate(env_id: str, num_envs: int, steps: int = 200) -> float:
    """Raw env-steps/s of the jax backend (compiled loop, random blue actions, auto-reset, observations)."""
    from ..envs import env_config, make_env
    from .rates import raw_env_rate
    env = make_env(env_config(env_id))
    return raw_env_rate(env, num_envs, n_steps=steps, repeats=2, with_obs=True)


def vmas_rate(env_id: str, num_envs: int, steps: int = 20) -> float | None:
    """Raw env-steps/s of the vmas backend's batched env as the host loop steps it; None without the extra."""
    try:
        import torch
        import vmas  # noqa: F401  (whether the extra is installed)
    except ImportError:
        return None
    from ..envs import env_config, make_env
    task = make_env(env_config(env_id, {"backend": "vmas"}))
    env = task.make_vec(num_envs, device="cpu", seed=0)
    env.reset()
    g = torch.Generator().manual_seed(0)
    for _ in range(3):
        env.step(torch.randint(0, task.n_actions, (num_envs, task.n_agents), generator=g))
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(torch.randint(0, task.n_actions, (num_envs, task.n_agents), generator=g))
    return num_envs * steps / (time.perf_counter() - t0)


def fork_rate(fork: Path, task: str, num_envs: int, steps: int) -> float | None:
    """Raw env-steps/s of the paper's fork (its side venv and driver), None when ``fork`` is not given."""
    if fork is None:
        return None
    py = Path(fork) / "venv" / "bin" / "python"
    if not py.exists():
        raise ConfigError(f"--fork {fork}: no venv there; make it with bash benchmarks/football_fork_venv.sh {fork}")
    out = subprocess.run([str(py), str(ROOT / "benchmarks" / "football_fork_driver.py"), "speed", "--task", task,
                          "--envs", str(num_envs), "--steps", str(steps)], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])["env_steps_per_s"]


@dataclasses.dataclass
class EnvRate:
    """Raw env-steps/s of the 4v4 target at ``envs`` environments: ours, vmas 1.5.2's and the fork's."""
    envs: int
    jax: float
    vmas: float | None
    fork: float | None
    jax_over_vmas: float | None
    jax_over_fork: float | None


@dataclasses.dataclass
class TrainRate:
    """One learner trained on the attack drill: its speed; for the paper's learner, also its useful FLOP/s."""
    backend: str
    runs: int
    steps_per_run: int
    hidden: list[int]
    epochs: int
    compile_s: float
    train_s: float
    env_steps_per_s: float
    useful_flop_per_s: float | None = None
    useful_flop_per_s_without_env: float | None = None
    matmul_flop_per_s: float | None = None

    def to_json(self) -> dict:
        flops = ("useful_flop_per_s", "useful_flop_per_s_without_env", "matmul_flop_per_s")
        return {k: v for k, v in dataclasses.asdict(self).items() if k not in flops or v is not None}


@dataclasses.dataclass
class FootballNumbers:
    """What ``medoe bench football`` measured (``bench-football.json``)."""
    env: list[EnvRate] = dataclasses.field(default_factory=list)
    training: list[TrainRate] = dataclasses.field(default_factory=list)

    def to_json(self) -> dict:
        return {"env": [dataclasses.asdict(r) for r in self.env], "training": [r.to_json() for r in self.training]}


def train_rate(env_id: str, runs: int, steps_per_run: int, hidden, epochs: int, backend: str,
               out: Path) -> tuple[TrainRate, object]:
    """The learner's ``TrainRate`` and its config."""
    from ..train.config import load_config
    from ..train.trainers import make_trainer
    config = ROOT / "configs" / "football" / "attack.yaml"
    if not config.is_file():
        raise ConfigError(f"benchmark config {config} not found: run the benchmarks from a clone of the repository")
    net = "[" + ", ".join(str(h) for h in hidden) + "]"
    cfg = load_config(config, [f"seeds={runs}", f"total_steps={steps_per_run}", "eval.period=0", "eval.at_start=false",
                               "checkpoint.period=0", "log.progress=off", f"env.id={env_id}",
                               f"env.backend={backend}", f"algo.actor.hidden={net}", f"algo.critic.hidden={net}",
                               f"algo.n_epochs={epochs}"])
    trainer = make_trainer(cfg, out / f"{backend}-{'x'.join(map(str, hidden))}-e{epochs}", progress="off")
    summary = trainer.run()
    rate = summary.env_steps_per_s or summary.timing.get("training_env_steps_per_s")
    return TrainRate(backend, runs, summary.steps_per_run, list(hidden), epochs, summary.compile_s, summary.train_s,
                     rate), cfg


def football(sizes=(1024, 4096), training: bool = True, out: str | None = None, quick: bool = False,
             fork: str | None = None, host: bool = False, train_steps: int = 1_000_000):
    from ..core.runtime import setup_jax
    setup_jax()
    root = Path(out) if out else Path(tempfile.mkdtemp(prefix="medoe-bench-football-"))
    import platform
    import jax
    print(f"VMAS football, 4v4 target, the AI playing, random blue actions, auto-reset; {platform.processor() or ''}"
          f" {len(jax.devices('cpu'))} CPU device(s), JAX {jax.__version__}")
    print(f"{'envs':>6} {'jax':>12} {'vmas 1.5.2':>12} {'fork':>10} {'jax / vmas':>11} {'jax / fork':>11}")
    rows = FootballNumbers()
    for e in sizes:
        steps = 40 if quick else 200
        r_jax = jax_rate("football", e, steps)
        r_vmas = vmas_rate("football", e, 5 if quick else 20)
        r_fork = fork_rate(fork, "target", e, 3 if quick else 8) if fork else None
        row = EnvRate(e, r_jax, r_vmas, r_fork, r_jax / r_vmas if r_vmas else None, r_jax / r_fork if r_fork else None)
        rows.env.append(row)
        cell = lambda v, f="{:>12,.0f}": f.format(v) if v else f"{'-':>12}"     # noqa: E731
        print(f"{e:>6} {r_jax:>12,.0f} {cell(r_vmas)} {cell(r_fork, '{:>10,.0f}')} "
              f"{cell(row.jax_over_vmas, '{:>10.1f}x')} {cell(row.jax_over_fork, '{:>10.0f}x')}", flush=True)
    if not training:
        return rows
    steps = 131_072 if quick else train_steps
    print(f"\nTraining on the attack drill, P = 4 runs x 256 envs x 64 steps per update, {steps:,} steps per run, "
          f"evaluation off")
    print(f"{'learner':<34} {'backend':<8} {'env-steps/s':>12} {'compile s':>10}")
    cases = [((64, 64), 2, "jax")] + ([((64, 64), 2, "vmas")] if host else []) + [((256, 256, 128), 8, "jax")]
    for hidden, epochs, backend in cases:
        n = steps if hidden == (64, 64) else max(steps // 8, 65_536)
        r, cfg = train_rate("football-attack", 4, n, hidden, epochs, backend, root)
        label = f"MLP {list(hidden)} x {epochs} epochs"
        print(f"{label:<34} {backend:<8} {r.env_steps_per_s:>12,.0f} {r.compile_s:>10.1f}", flush=True)
        rows.training.append(r)
    from ..envs import make_env
    from .flops import matmul_rate, ppo_flops_per_update
    paper = rows.training[-1]                       # the paper's learner, the last case (cfg: its config)
    env = make_env(cfg.env)
    work = ppo_flops_per_update(cfg.algo, env)["flop_per_update"]
    updates = paper.steps_per_run / (cfg.algo.n_envs * cfg.algo.n_steps) * paper.runs
    useful = work * updates / paper.train_s
    env_alone = paper.steps_per_run * paper.runs / jax_rate("football-attack", 4 * cfg.algo.n_envs, 100)
    useful_learner = work * updates / max(paper.train_s - env_alone, 1e-9)
    large = matmul_rate(2048, 2048, 2048, inner=2)
    paper.useful_flop_per_s, paper.useful_flop_per_s_without_env, paper.matmul_flop_per_s = useful, useful_learner, large
    print(f"\nthe paper's learner: {useful / 1e9:.1f} GFLOP/s useful = {useful / large:.0%} of this CPU's float32 "
          f"matmul rate ({large / 1e9:.0f} GFLOP/s, 2048^3, measured now); without the environment's "
          f"{env_alone:.0f} s of {paper.train_s:.0f} s: {useful_learner / large:.0%}")
    if host and len(rows.training) > 2:
        jax_small, host_small = rows.training[0], rows.training[1]
        print(f"compiled loop (jax) / host loop (vmas), MLP [64, 64] x 2: "
              f"{jax_small.env_steps_per_s / host_small.env_steps_per_s:.1f}x")
    (root / "bench-football.json").write_text(json.dumps(rows.to_json(), indent=1, default=float) + "\n")
    print(f"(numbers in {root / 'bench-football.json'})")
    return rows
