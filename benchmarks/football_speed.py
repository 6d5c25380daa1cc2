"""VMAS football: the jax backend against the vmas backend and the paper's fork, and training speed (the same
as `medoe bench football`; its docstring in src/medoe/studies/bench_football.py says what each number is).

    .venv/bin/python benchmarks/football_speed.py [--envs 1024,4096] [--fork DIR] [--host] [--no-training]
"""

import argparse

from medoe.studies.bench import football_speed

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", default="1024,4096")
    parser.add_argument("--fork", default=None)
    parser.add_argument("--host", action="store_true")
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--no-training", action="store_true")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    football_speed([int(e) for e in args.envs.split(",")], training=not args.no_training, out=args.out,
                   quick=args.quick, fork=args.fork, host=args.host, train_steps=args.steps)
