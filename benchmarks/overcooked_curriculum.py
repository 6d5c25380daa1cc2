"""The paper's Overcooked study end to end (same as `medoe bench overcooked-curriculum`): Left and Right
source teams, DoE classifiers, Naive STC / STC + BP / MEDoE fine-tuning, IPPO and MAPPO from scratch; per arm
the normalised return over training and `curves.png`.

    .venv/bin/python benchmarks/overcooked_curriculum.py --quick [--out DIR]   # about an hour on a laptop CPU
    .venv/bin/python benchmarks/overcooked_curriculum.py --scale 30 [--out DIR] # the paper's budgets / 30
"""

import argparse

from medoe.studies.bench import overcooked_curriculum

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="the laptop preset (see medoe.studies.bench)")
    parser.add_argument("--scale", type=int, default=30, help="without --quick: divide the paper's budgets by this")
    parser.add_argument("--out", default=None, help="where the zoo and runs go (default: a temporary folder)")
    args = parser.parse_args()
    overcooked_curriculum(out=args.out, quick=args.quick, scale=args.scale)
