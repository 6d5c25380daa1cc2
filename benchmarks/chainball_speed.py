"""Speed of tabular IPPO populations on Chainball-11 (same as `medoe bench chainball`).

    .venv/bin/python benchmarks/chainball_speed.py [--populations 1,16,48,256] [--steps N]
"""

import argparse

from medoe.studies.bench import chainball_speed

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--populations", default="1,16,48,256")
    parser.add_argument("--steps", type=int, default=None, help="env steps per run (default: by population size)")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    chainball_speed([int(p) for p in args.populations.split(",")], steps_per_run=args.steps, out=args.out)
