"""How a device computes its runs (``batching``), measured: env-steps/s of the real trainer per batching mode.

    .venv/bin/python benchmarks/batching.py chainball [--populations 1,48,256] [--modes vmap,loop,blocks:8]
    .venv/bin/python benchmarks/batching.py overcooked [--populations 1,4,16]
    .venv/bin/python benchmarks/batching.py qmix [--populations 16]

Each population is trained once per mode, the modes back to back (interleaved per population), with
evaluation, logging and checkpoints as configured; the rate is training env-steps/s over all runs (compile
excluded). A mode is ``vmap``, ``loop`` or ``blocks:B`` (B runs per block). Prints the CPU model and JAX.
"""

import argparse
import platform
import subprocess
import tempfile
from pathlib import Path

import jax

from medoe.train.trainers import Trainer

from medoe.train.config import load_config
from medoe.core.runtime import setup_jax

ROOT = Path(__file__).resolve().parents[1]
SETUPS = {   # config, overrides, steps per run by population
    "chainball": ("configs/chainball/ippo.yaml", ["eval.period=20000"],
                  lambda p: max(40_000, min(400_000, round(4_000_000 / p / 8_000) * 8_000))),
    "overcooked": ("configs/overcooked/ippo.yaml", ["algo.n_envs=32", "eval.period=0", "checkpoint.period=0"],
                   lambda p: 4096 * max(1, 16 // p)),
    "qmix": ("configs/chainball/qmix.yaml", ["eval.period=0", "checkpoint.period=0"], lambda p: 57_600),
}


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        line = next(ln for ln in out.splitlines() if ln.startswith("Model name"))
        flags = next((ln for ln in out.splitlines() if ln.startswith("Flags")), "")
        isa = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "no AVX2"
        return f"{line.split(':', 1)[1].strip()} ({isa})"
    except (OSError, subprocess.CalledProcessError, StopIteration):
        return platform.processor() or "unknown CPU"


def mode_overrides(mode: str) -> list[str]:
    if mode.startswith("blocks:"):
        return ["batching=blocks", f"block_size={int(mode.split(':')[1])}"]
    return [f"batching={mode}"]


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("setup", choices=sorted(SETUPS))
    parser.add_argument("--populations", default=None)
    parser.add_argument("--modes", default=None)
    parser.add_argument("--steps", type=int, default=None, help="env steps per run (default: by population)")
    args = parser.parse_args()
    setup_jax()
    config, extra, steps_for = SETUPS[args.setup]
    pops = [int(p) for p in (args.populations or {"chainball": "1,48,256", "overcooked": "1,4,16",
                                                  "qmix": "16"}[args.setup]).split(",")]
    modes = (args.modes or ("vmap,loop,blocks:8" if args.setup == "chainball" else "loop,blocks:2")).split(",")
    print(f"{args.setup}: {cpu_model()}, {len(jax.devices('cpu'))} CPU device(s), jax {jax.__version__}")
    print(f"{'P':>5} {'steps/run':>10} " + " ".join(f"{m:>12}" for m in modes) + "   (training env-steps/s)")
    root = Path(tempfile.mkdtemp(prefix="medoe-batching-"))
    for p in pops:
        steps = args.steps or steps_for(p)
        rates = []
        for mode in modes:
            cfg = load_config(ROOT / config, [f"seeds={p}", f"total_steps={steps}", "log.progress=off",
                                              *extra, *mode_overrides(mode)])
            summary = Trainer(cfg, root / f"P{p}-{mode.replace(':', '')}", progress="off").run()
            rates.append(summary.env_steps_per_s)
        print(f"{p:>5} {steps:>10,} " + " ".join(f"{r:>12,.0f}" for r in rates), flush=True)


if __name__ == "__main__":
    main()
