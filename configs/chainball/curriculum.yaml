# The paper's Chainball study (section 4-5): Def team (target agents alice, bob) and Att team (carol, dave),
# 4 seeds each, 100k steps; the 16 pairings x 3 seeds for each of Naive STC, STC + BP and MEDoE, 1M steps;
# IPPO, MAPPO and QMIX from scratch, 16 seeds, 1M steps.
#   medoe curriculum run configs/chainball/curriculum.yaml
# The ablation (8 cells x 16 pairings): add finetune.arms=[medoe-Tak,medoe-Ta-,...] or run
# `medoe bench chainball-curriculum --ablation`. profile: reference gives the authors' code's behaviour.
name: chainball
profile: paper
agents: [alice, bob, carol, dave]
sources:
  - {name: def, task: def.yaml, team: [alice, bob], seeds: 4}
  - {name: att, task: att.yaml, team: [carol, dave], seeds: 4}
combine: all-pairs
classifier: {hidden: [128]}
finetune:
  task: finetune.yaml
  arms: [naive, bp, medoe]
  seeds: 3
  seed: 1
  kl_coef: 0.005
baselines:
  - {name: ippo, task: ippo.yaml, seeds: 16}
  - {name: mappo, task: mappo.yaml, seeds: 16}
  - {name: qmix, task: qmix.yaml, seeds: 16}

# budget=quick (`medoe curriculum run configs/chainball/curriculum.yaml budget=quick`, `medoe reproduce chainball
# --budget quick`, `medoe bench chainball-curriculum --quick`): the study on a 2-core laptop CPU in about a
# minute: 2 teams per drill (2 x 2 = 4 target teams), 1 fine-tuning seed of 200k steps per arm and team,
# IPPO, MAPPO and QMIX from scratch with 4 seeds of 200k steps.
# budget=smoke: the same stages at toy budgets (8k steps everywhere), for tests that kill and rerun a whole
# reproduction (tests/test_chaos.py); nothing learns.
budgets:
  smoke:
    sources.0.seeds: 2
    sources.1.seeds: 2
    sources.0.overrides: [total_steps=8000, eval.period=4000, checkpoint.period=4000]
    sources.1.overrides: [total_steps=8000, eval.period=4000, checkpoint.period=4000]
    finetune.seeds: 1
    finetune.overrides: [total_steps=8000, eval.period=4000, checkpoint.period=4000, checkpoint.snapshots=2]
    baselines.0.seeds: 2
    baselines.0.overrides: [total_steps=8000, eval.period=4000, checkpoint.period=4000]
    baselines.1.seeds: 2
    baselines.1.overrides: [total_steps=8000, eval.period=4000, checkpoint.period=4000]
    baselines.2.seeds: 2
    baselines.2.overrides: [total_steps=8000, eval.period=4000, checkpoint.period=4000]
  quick:
    sources.0.seeds: 2
    sources.1.seeds: 2
    finetune.seeds: 1
    finetune.overrides: [total_steps=200000]
    baselines.0.seeds: 4
    baselines.0.overrides: [total_steps=200000]
    baselines.1.seeds: 4
    baselines.1.overrides: [total_steps=200000]
    baselines.2.seeds: 4
    baselines.2.overrides: [total_steps=200000]
