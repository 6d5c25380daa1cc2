# The paper's Overcooked study (split-room salad kitchen): Left and Right source teams, 4 seeds each, 3M steps
# (the authors' cooking_zoo); the target's left cook (alice) comes from a Left run, its right cook (bob) from a
# Right run: 4 x 4 = 16 target teams, each fine-tuned with Naive STC, STC + BP and MEDoE for 10M steps with
# snapshots every 1% (the forgetting study); IPPO, MAPPO and QMIX from scratch, 16 seeds, 30M steps.
#   medoe curriculum run configs/overcooked/curriculum.yaml
#   medoe forgetting runs/overcooked/overcooked-finetune-<hash> --env spawn=fixed
# Observations are 21 features in every task, so no padding. The budgets are the paper's; on a laptop CPU
# they take days: `medoe bench overcooked-curriculum --quick` runs a scaled-down version (see benchmarks/README.md).
name: overcooked
profile: paper
agents: [alice, bob]
sources:
  - {name: left, task: left.yaml, team: [alice, null], seeds: 4}
  - {name: right, task: right.yaml, team: [null, bob], seeds: 4}
combine: all-pairs
classifier: {hidden: [128]}
finetune:
  task: finetune.yaml
  arms: [naive, bp, medoe]
  seeds: 1
  seed: 1
  kl_coef: 0.005
baselines:
  - {name: ippo, task: ippo.yaml, seeds: 16}
  - {name: mappo, task: mappo.yaml, seeds: 16}
  - {name: qmix, task: qmix.yaml, seeds: 16}
