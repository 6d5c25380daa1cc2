"""The paper's VMAS football study end to end (same as `medoe bench football-curriculum`): defence and attack
drill teams, DoE classifiers, Naive STC / STC + BP / MEDoE fine-tuning of the 4v4 target, from-scratch
baselines; per arm the normalised return over training and `curves.png`.

    .venv/bin/python benchmarks/football_curriculum.py --quick [--out DIR]   # budget: quick, about an hour
"""

import argparse

from medoe.studies.bench import football_curriculum

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="the file's budget: quick (else the paper's budgets)")
    parser.add_argument("--out", default=None, help="where the zoo and runs go (default: a temporary folder)")
    args = parser.parse_args()
    football_curriculum(out=args.out, quick=args.quick)
