"""The GPU check: one short script that says what medoe does on one GPU (``benchmarks/gpu_check.sh`` runs it).

Prints, each with the device it ran on:

1. Overcooked raw env-steps/s (random joint actions, auto-reset, observations computed) at 4,096 and 16,384
   environments, and IPPO training env-steps/s with the paper's MLP settings at 4,096 environments per run;
2. the VMAS football host loop (vmas on the GPU through a CUDA build of torch) at 4,096 environments:
   raw simulator steps/s and PPO training env-steps/s on the attack drill;
3. a Chainball population (256 runs of tabular IPPO);
4. whether a short Chainball run gives the CPU's numbers: the final parameters of the same config on both
   devices, compared (XLA's GPU and CPU kernels round differently, so "close", not "identical").

``--device cpu`` runs the same steps on the CPU (to check the script itself where no GPU is lent);
``--quick`` shrinks every budget. Nothing here is a test: the numbers are printed, not asserted.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from medoe.bench import raw_env_rate  # noqa: E402
from medoe.envs import env_config, make_env  # noqa: E402
from medoe.runner import Trainer, load_config  # noqa: E402
from medoe.runtime import setup_jax  # noqa: E402


def train_rate(config: str, overrides: list[str], out: Path, trainer_cls=None) -> tuple[float, dict]:
    from medoe.trainers import make_trainer
    cfg = load_config(ROOT / "configs" / config, [*overrides, "log.progress=off", "log.tensorboard=false",
                                                  "eval.at_start=false", "eval.period=0", "checkpoint.period=0"])
    trainer = make_trainer(cfg, out)
    summary = trainer.run()
    t = summary["timing"]
    return t.get("training_env_steps_per_s") or t["env_steps_per_s"], summary


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", choices=["gpu", "cpu"], default="gpu")
    parser.add_argument("--quick", action="store_true", help="small budgets: check that the script runs")
    args = parser.parse_args()
    setup_jax()
    dev = args.device
    try:
        device = jax.devices(dev)[0]
    except RuntimeError:
        print(f"JAX finds no {dev} device (install the cuda extra: pip install -e '.[cuda]')")
        return 1
    print(f"JAX {jax.__version__} on {device} ({device.device_kind}); devices: {jax.devices()}")
    root = Path(tempfile.mkdtemp(prefix="medoe-gpu-check-"))
    q = args.quick
    t_all = time.perf_counter()

    # 1. Overcooked
    env = make_env(env_config("overcooked"))
    with jax.default_device(device):
        for n in (256, 1024) if q else (4096, 16384):
            rate = raw_env_rate(env, n, n_steps=200 if q else 1000, repeats=2, with_obs=True)
            print(f"[overcooked] raw, {n:,} envs: {rate:,.0f} env-steps/s", flush=True)
    envs = 256 if q else 4096
    rate, _ = train_rate("overcooked/ippo.yaml", [f"device={dev}", "seeds=1", f"algo.n_envs={envs}",
                                                  f"total_steps={envs * 16 * (2 if q else 8)}"], root / "oc")
    print(f"[overcooked] IPPO training (paper MLP settings), {envs:,} envs x 1 run: {rate:,.0f} env-steps/s",
          flush=True)

    # 2. VMAS football, host loop with vmas on the device
    try:
        import torch
        from medoe.envs.football_vmas import torch_device
        tdev = torch_device(dev)
        task = make_env(env_config("football-attack"))
        fenvs = 256 if q else 4096
        venv = task.make_vec(fenvs, device=tdev, seed=0)
        venv.reset()
        actions = torch.randint(0, 5, (fenvs, 2), device=tdev)
        steps = 20 if q else 100
        for _ in range(3):
            venv.step(actions)
        if tdev.type == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        for _ in range(steps):
            venv.step(actions)
        if tdev.type == "cuda":
            torch.cuda.synchronize()
        print(f"[football] vmas on {tdev}, {fenvs:,} envs: {fenvs * steps / (time.perf_counter() - t0):,.0f} raw "
              f"env-steps/s", flush=True)
        rate, _ = train_rate("football/attack.yaml", [f"device={dev}", "seeds=1", f"algo.n_envs={fenvs}",
                                                      f"total_steps={fenvs * 64 * 2}"], root / "fb")
        print(f"[football] host-loop PPO training (paper settings), {fenvs:,} envs: {rate:,.0f} env-steps/s",
              flush=True)
    except Exception as err:          # report and go on: the other checks still tell something
        print(f"[football] failed: {type(err).__name__}: {err}", flush=True)

    # 3. a Chainball population
    rate, _ = train_rate("chainball/ippo.yaml", [f"device={dev}", f"seeds={32 if q else 256}",
                                                 f"total_steps={20_000 if q else 200_000}"], root / "cb")
    print(f"[chainball] tabular IPPO, {32 if q else 256} runs: {rate:,.0f} env-steps/s", flush=True)

    # 4. the same short run on the CPU and on the device
    finals = {}
    for d in ("cpu", dev):
        cfg = load_config(ROOT / "configs/chainball/ippo.yaml", [f"device={d}", "seeds=4", "total_steps=20000",
                                                                 "log.progress=off", "log.tensorboard=false",
                                                                 "eval.period=0"])
        trainer = Trainer(cfg, root / f"match-{d}")
        summary = trainer.run()
        finals[d] = (np.asarray(jax.device_get(trainer.final_states.params["actor"]["w"])),
                     [r["eval/normalised_return"] for r in summary["per_run"]])
    diff = float(np.abs(finals["cpu"][0] - finals[dev][0]).max())
    print(f"[match] Chainball 4 runs x 20k steps, CPU vs {dev}: max |actor logits difference| {diff:.2e}; final "
          f"normalised returns CPU {np.round(finals['cpu'][1], 3).tolist()}, {dev} "
          f"{np.round(finals[dev][1], 3).tolist()}", flush=True)
    print(f"total {time.perf_counter() - t_all:.0f} s; runs in {root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
