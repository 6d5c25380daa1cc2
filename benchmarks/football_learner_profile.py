"""Where one football run's PPO update spends its time (issue 55, "the learner beside it"): one run's rollout
and update ([64, 64] x 8 epochs, 256 envs x 64 steps: a 16,384-sample full-batch update) compiled as the
trainer compiles it, run once under JAX's profiler on one XLA CPU device, and every kernel's time given to a
class by its HLO instruction:

* ``dot, YNNPACK``: XLA's ``__ynn_fusion`` kernels (the forward dots and the backward input-gradient dots,
  some with a reduction fused in);
* ``dot, XLA``: plain ``dot`` instructions (the weight gradients, contracted over the 16,384 samples);
* ``elementwise``: XLA's loop fusions (ReLU and its gradient, biases, the loss terms, Adam, transposes);
* ``simulator``: kernels inside the football env's named scopes (the rollout's 64 steps);
* ``other``: the rest (loops, copies, the random draws).

    .venv/bin/python benchmarks/football_learner_profile.py [--env football] [--hidden 64,64]

It also prints the update's dot FLOPs, counted from the layer sizes, and the rate of the whole step. Pin it to one core
(``taskset -c 1``) to read per-core rates; kernels' times include the profiler's own cost.
"""

import argparse
import collections
import glob
import re
import tempfile
import time
from pathlib import Path

import jax

from medoe.algos import make_algo
from medoe.envs.build import build_env
from medoe.train.config import load_config

ROOT = Path(__file__).resolve().parents[1]
ENV_SCOPES = ("ai", "off_ball", "shoot_or_pass", "shot_lanes", "pass_values", "go_to", "physics", "observations",
              "reset")
LINE = re.compile(r'^\s+(?:ROOT )?%([\w.\-]+) = (.*)$')


def kernel_classes(hlo_text: str) -> dict:
    """instruction name -> class, for every instruction of the compiled module."""
    classes = {}
    for line in hlo_text.splitlines():
        m = LINE.match(line)
        if not m:
            continue
        name, rest = m.groups()
        op_name = re.search(r'op_name="([^"]*)"', rest)
        scopes = op_name.group(1).split("/") if op_name else []
        opcode = re.search(r'\s([a-z][a-z\-]*)\(', " " + rest.split(", metadata=")[0])
        opcode = opcode.group(1) if opcode else ""
        if any(s in ENV_SCOPES for s in scopes):
            classes[name] = "simulator"
        elif "__ynn_fusion" in rest:
            classes[name] = "dot, YNNPACK"
        elif opcode == "dot":
            classes[name] = "dot, XLA"
        elif opcode == "fusion" and "kind=kLoop" in rest:
            classes[name] = "elementwise"
        else:
            classes[name] = "other"
    return classes


def update_flops(algo, cfg, hidden: list[int]) -> float:
    """The update's dot FLOPs counted from the layer sizes: per sample and epoch a forward pass of the actor
    (obs -> hidden -> actions) and the critic (-> 1) and a backward pass of twice that, over every agent's
    samples and the epochs (the advantage's and the diagnostics' forward passes left out)."""
    def forward(sizes):
        return sum(2 * a * b for a, b in zip(sizes[:-1], sizes[1:]))
    obs, n_actions, n_agents = algo.env.obs_dim, algo.env.n_actions, algo.env.n_agents
    per_sample = 3 * (forward([obs, *hidden, n_actions]) + forward([obs, *hidden, 1]))
    return per_sample * n_agents * cfg.algo.n_envs * cfg.algo.n_steps * cfg.algo.n_epochs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="football")
    parser.add_argument("--hidden", default="64,64")
    args = parser.parse_args()
    hidden = "[" + ", ".join(args.hidden.split(",")) + "]"
    cfg = load_config(ROOT / "configs" / "football" / "attack.yaml",
                      [f"env.id={args.env}", f"algo.actor.hidden={hidden}", f"algo.critic.hidden={hidden}",
                       "algo.n_epochs=8"])
    algo = make_algo(cfg.algo.for_population(False), build_env(cfg), None, cfg.total_steps)  # as make_trainer
    state, hp = algo.init(jax.random.PRNGKey(0)), algo.default_hyper()
    compiled = jax.jit(lambda s, h: algo.train_step(s, h)[0]).lower(state, hp).compile()
    classes = kernel_classes(compiled.as_text())
    flops = update_flops(algo, cfg, [int(h) for h in args.hidden.split(",")])
    state = jax.block_until_ready(compiled(state, hp))
    t0 = time.perf_counter()
    state = jax.block_until_ready(compiled(state, hp))
    wall = time.perf_counter() - t0
    per_class = collections.Counter()
    with tempfile.TemporaryDirectory() as trace:
        with jax.profiler.trace(trace):
            jax.block_until_ready(compiled(state, hp))
        from jax._src.profiler import ProfileData
        data = ProfileData.from_file(glob.glob(f"{trace}/**/*.xplane.pb", recursive=True)[0])
    for plane in data.planes:
        for line in plane.lines:
            for event in line.events:
                if event.name in classes:
                    per_class[classes[event.name]] += event.duration_ns / 1e6
    total = sum(per_class.values())
    print(f"{args.env}, one run, hidden {hidden} x 8 epochs, 256 envs x 64 steps: {wall * 1e3:.0f} ms per rollout "
          f"and update (unprofiled); {flops / 1e9:.1f} GFLOP of the update's dots (layer sizes), {flops / wall / 1e9:.1f} GFLOP/s over the whole step")
    for name, ms in per_class.most_common():
        print(f"  {name:14s}{ms:9.1f} ms  {ms / total:5.0%}")


if __name__ == "__main__":
    main()
