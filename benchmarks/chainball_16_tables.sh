#!/usr/bin/env bash
# The 16-table Chainball study of docs/chainball.md ("Chainball over many tables"), then its report:
#
#   bash benchmarks/chainball_16_tables.sh [OUT]        # default runs/chainball-16-tables (git ignores runs/)
#
# 1. per target table K = 1..16, the paper budget: 4 + 4 source teams x 100k, Naive STC, STC + BP and MEDoE
#    over 16 pairings x 3 seeds (48 runs per arm) x 1M, IPPO and MAPPO from scratch 16 seeds x 1M (QMIX is
#    left out: its one table is in docs/chainball.md);
# 2. per table, the temperature claim's two ablation cells (medoe-Tak, medoe--ak) over the 16 pairings at one
#    seed, reusing that table's zoo teams and classifiers;
# 3. medoe report OUT/runs.
# Every stage is hashed and skipped when done, so a rerun of the same command resumes. About 2 h on an idle
# 2-core machine (docs/chainball.md: 6,833 s of populations' compile and training time, measured under load).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/chainball-16-tables}
medoe=${MEDOE:-$( [ -x .venv/bin/medoe ] && echo .venv/bin/medoe || echo medoe )}
"$medoe" bench chainball-curriculum --table-seeds 1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16 --out "$out" \
  'baselines=[{name: ippo, task: ippo.yaml, seeds: 16}, {name: mappo, task: mappo.yaml, seeds: 16}]'
for k in $(seq 1 16); do
  "$medoe" curriculum run configs/chainball/curriculum.yaml name=chainball-ablation-t"$k" \
    'finetune.arms=[medoe-Tak,medoe--ak]' finetune.seeds=1 'baselines=[]' "task_overrides=[env.table_seed=$k]" \
    --zoo "$out/zoo" --out-dir "$out/runs"
done
"$medoe" report "$out/runs"
