# The paper's Overcooked study (split-room salad kitchen): Left and Right source teams, 4 seeds each, 3M steps
# (the authors' cooking_zoo); the target's left cook (alice) comes from a Left run, its right cook (bob) from a
# Right run: 4 x 4 = 16 target teams, each fine-tuned with Naive STC, STC + BP and MEDoE for 10M steps with
# snapshots every 1% (the forgetting study); IPPO, MAPPO and QMIX from scratch, 16 seeds, 30M steps.
#   medoe curriculum run configs/overcooked/curriculum.yaml
#   medoe forgetting runs/overcooked/overcooked-finetune-<hash> --env spawn=fixed
# Observations are 21 features in every task, so no padding. The budgets are the paper's; on a laptop CPU
# they take days: budget=quick (below) runs a scaled-down version (see benchmarks/README.md):
#   medoe curriculum run configs/overcooked/curriculum.yaml budget=quick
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

# budget=quick (`medoe curriculum run configs/overcooked/curriculum.yaml budget=quick`, `medoe reproduce
# overcooked --budget quick`, `medoe bench overcooked-curriculum --quick`): the study on a 2-core laptop CPU in
# under an hour: 2 Left source runs of 1M steps (Left, the chop-and-plate drill, is the slow one to learn:
# nothing at 200k), 2 Right runs of 300k, the 4 target teams x 3 arms fine-tuned for 300k, IPPO and MAPPO from
# scratch 2 seeds x 1.6M (the curriculum's total, sub-task steps included; QMIX left out). 20 evaluations and 4
# checkpoints per stage.
budgets:
  quick:
    sources.0.seeds: 2
    sources.1.seeds: 2
    sources.0.overrides: [total_steps=1000000, eval.period=50000, checkpoint.period=250000]
    sources.1.overrides: [total_steps=300000, eval.period=15000, checkpoint.period=75000]
    finetune.overrides: [total_steps=300000, eval.period=15000, checkpoint.period=75000]
    baselines:
      - {name: ippo, task: ippo.yaml, seeds: 2,
         overrides: [total_steps=1600000, eval.period=80000, checkpoint.period=400000]}
      - {name: mappo, task: mappo.yaml, seeds: 2,
         overrides: [total_steps=1600000, eval.period=80000, checkpoint.period=400000]}
