"""VMAS football: our layer against raw vmas, and host-loop training speed (same as `medoe bench football`).

    .venv/bin/python benchmarks/football_speed.py [--envs 32,256,1024] [--no-training] [--quick]
"""

import argparse

from medoe.studies.bench import football_speed

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", default="32,256,1024")
    parser.add_argument("--no-training", action="store_true")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    football_speed([int(e) for e in args.envs.split(",")], training=not args.no_training, out=args.out,
                   quick=args.quick)
