"""Where one football run's PPO update spends its time (issue 55, "the learner beside it"): one run's
``train_step`` (its rollout and update: [64, 64] x 8 epochs, 256 envs x 64 steps, a 16,384-sample full-batch
update) jitted alone (the trainer runs the same step in a ``fori_loop``, mapped over its runs), run once under
JAX's profiler on one XLA CPU device, and every kernel's time given to a class by its HLO instruction:

* ``dot, YNNPACK``: XLA's ``__ynn_fusion`` kernels (the forward dots and the backward input-gradient dots,
  some with a reduction fused in; the rollout's forward passes too);
* ``dot, XLA``: plain ``dot`` instructions (the weight gradients, contracted over the 16,384 samples);
* ``XLA fusions``: XLA's own fused kernels (ReLU and its gradient, biases, the loss terms, Adam, transposes,
  the bias gradients' and the loss's reductions);
* ``simulator``: kernels inside the football env's named scopes (the rollout's 64 steps; the env's few
  operations outside them, its outcome and the reset's selects, count as fusions or other);
* ``other``: the rest (loops, copies, the random draws).

    .venv/bin/python benchmarks/football_learner_profile.py [--env football] [--hidden 64,64] [--top 12]

It also prints the update's dot FLOPs, counted from the layer sizes, the rate of the whole step, and with
``--top N`` the N longest kernels with their output shapes. Pin it to one core (``taskset -c 1``) to read
per-core rates; kernels' times include the profiler's own cost.
"""

import argparse
import collections
import glob
import re
import tempfile
import time
from pathlib import Path

import jax

from football_profile import SCOPES as ENV_SCOPES     # the football env's named scopes
from medoe.algos import make_algo
from medoe.envs.build import build_env
from medoe.train.config import load_config

ROOT = Path(__file__).resolve().parents[1]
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
        elif opcode == "fusion":
            classes[name] = "XLA fusions"
        else:
            classes[name] = "other"
    return classes


def update_flops(algo, cfg, hidden: list[int]) -> float:
    """The update's dot FLOPs counted from the layer sizes: per sample and epoch a forward pass of the actor
    (obs -> hidden -> actions) and the critic (-> 1), and a backward pass of each layer's weight gradient and,
    but for the first layer (nothing differentiates the observations), its input gradient, each as costly
    as the forward; over every agent's samples and the epochs (the rollout's, the advantage's and the
    diagnostics' forward passes left out)."""
    def training(sizes):
        layers = [2 * a * b for a, b in zip(sizes[:-1], sizes[1:])]
        return 3 * sum(layers) - layers[0]
    obs, n_actions, n_agents = algo.env.obs_dim, algo.env.n_actions, algo.env.n_agents
    per_sample = training([obs, *hidden, n_actions]) + training([obs, *hidden, 1])
    return per_sample * n_agents * cfg.algo.n_envs * cfg.algo.n_steps * cfg.algo.n_epochs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="football")
    parser.add_argument("--hidden", default="64,64")
    parser.add_argument("--top", type=int, default=0, help="also list the N longest kernels")
    args = parser.parse_args()
    hidden = "[" + ", ".join(args.hidden.split(",")) + "]"
    cfg = load_config(ROOT / "configs" / "football" / "attack.yaml",
                      [f"env.id={args.env}", f"algo.actor.hidden={hidden}", f"algo.critic.hidden={hidden}",
                       "algo.n_epochs=8"])
    algo = make_algo(cfg.algo.for_population(False), build_env(cfg), None, cfg.total_steps)  # as make_trainer
    state, hp = algo.init(jax.random.PRNGKey(0)), algo.default_hyper()
    compiled = jax.jit(lambda s, h: algo.train_step(s, h)[0]).lower(state, hp).compile()
    text = compiled.as_text()
    classes = kernel_classes(text)
    shapes = {m.group(1): m.group(2).split(" ")[0] for m in map(LINE.match, text.splitlines()) if m}
    flops = update_flops(algo, cfg, [int(h) for h in args.hidden.split(",")])
    state = jax.block_until_ready(compiled(state, hp))
    t0 = time.perf_counter()
    state = jax.block_until_ready(compiled(state, hp))
    wall = time.perf_counter() - t0
    per_class, per_kernel = collections.Counter(), collections.Counter()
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
                    per_kernel[event.name] += event.duration_ns / 1e6
    total = sum(per_class.values())
    print(f"{args.env}, one run, hidden {hidden} x 8 epochs, 256 envs x 64 steps: {wall * 1e3:.0f} ms per rollout "
          f"and update (unprofiled); {flops / 1e9:.1f} GFLOP of the update's dots (layer sizes), "
          f"{flops / wall / 1e9:.1f} GFLOP/s over the whole step")
    for name, ms in per_class.most_common():
        print(f"  {name:14s}{ms:9.1f} ms  {ms / total:5.0%}")
    for name, ms in per_kernel.most_common(args.top):
        print(f"  {ms:7.1f} ms  {classes[name]:14s} {name}: {shapes.get(name, '')}")


if __name__ == "__main__":
    main()
