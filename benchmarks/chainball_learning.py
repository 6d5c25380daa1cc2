"""Learning on Chainball (same as `medoe bench chainball-learning`): IPPO on the Att and Def drills
(4 seeds, 100k steps) and IPPO / MAPPO from scratch on the 4-agent target (16 seeds, 1M steps).

    .venv/bin/python benchmarks/chainball_learning.py [--quick]
"""

import argparse

from medoe.studies.bench import chainball_learning

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="2-4 seeds and short budgets")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    chainball_learning(out=args.out, quick=args.quick)
