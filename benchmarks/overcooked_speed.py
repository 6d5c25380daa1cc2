"""Speed of the Overcooked kitchen, raw and in MLP IPPO training (same as `medoe bench overcooked`).

    .venv/bin/python benchmarks/overcooked_speed.py [--envs 1,32,1024,4096,8192] [--populations 1,4,16] [--steps N]
"""

import argparse

from medoe.studies.bench import overcooked_speed

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", default="1,32,1024,4096,8192")
    parser.add_argument("--populations", default="1,4,16")
    parser.add_argument("--steps", type=int, default=None, help="env steps per run (default 20480: 40 updates)")
    parser.add_argument("--no-training", action="store_true", help="environment speed only")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    overcooked_speed([int(e) for e in args.envs.split(",")], [int(p) for p in args.populations.split(",")],
                     steps_per_run=args.steps, training=not args.no_training, out=args.out)
