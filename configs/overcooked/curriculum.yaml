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
# budget=cpu (`medoe reproduce overcooked --budget cpu`): the largest study that finishes in about 4 hours on an
# idle 2-core CPU, sized so that every one of the paper's eight Overcooked claims can be decided, with the
# paper's run counts where they matter and shorter runs everywhere (the paper's budget is ~2e9 env steps; this
# one ~59M). Chosen from `--plan` (calibrated timings of every population, MEDOE_CALIBRATION_S=300) and the quick
# study's curves (benchmarks/README.md), never from the outcome of this study:
# * sources: all 4 Left x 4 Right teams, so 16 target teams as in the paper. Left (chop and plate) learns late:
#   0.00 at 200k, 1.00 by 800k in the quick study, so 1M; Right (deliver) learns in ~100k when it learns at all
#   (one of the quick study's two seeds had not at 300k), so 400k. N_tot's sub-task part: 1.4M per target team.
# * fine-tuning: the 16 teams x Naive STC / STC + BP / MEDoE x 1 seed = 16 runs per arm (the paper's count),
#   400k steps each, a third more than the quick study's 300k (where MEDoE's mean curve was still rising, 0.56
#   -> 0.70 over its last 60k); 100 snapshots for the forgetting study, 20 evaluations of 100 episodes. 600k
#   was the first choice; it was cut to 400k after the first minutes of the run, on the measured rate alone
#   (~7k env-steps/s for the 48-run population, with BP, the classifiers and other work beside it, where the
#   plan, which calibrates fine-tuning as training from scratch, had assumed ~14k), so that the study finishes in one
#   3-hour working session here, where a folder outside git may not survive to the next.
# * IPPO and MAPPO from scratch: 4 seeds x 1.8M, the curriculum's N_tot (1.4M + 400k), as the paper compares
#   them at equal total steps; the paper's 16 seeds x 30M are out of reach here (~3 h each).
# * QMIX from scratch: 2 seeds x 1.2M, just past the end of its epsilon schedule (1M steps to the 0.05 floor):
#   QMIX trains at about a tenth of PPO's rate here (~1.2k env-steps/s for 4 runs), so this is what the budget
#   affords; the ledger marks QMIX's claims as not tested when its runs stop before the floor.
# * ablation: the two cells the entropy/KL claim compares, medoe-Tak (MEDoE) and medoe-T--, over all 16 teams
#   (16 runs each, the paper's count); the other six cells over 2 teams (Figure 5's shape, not a verdict).
# * the forgetting study on the 48 fine-tuning runs (100 snapshots each), as the paper's Figure 4.
  cpu:
    sources.0.overrides: [total_steps=1000000, eval.period=50000, checkpoint.period=250000]
    sources.1.overrides: [total_steps=400000, eval.period=20000, checkpoint.period=100000]
    finetune.overrides: [total_steps=400000, eval.period=20000, checkpoint.period=100000]
    baselines:
      - {name: ippo, task: ippo.yaml, seeds: 4,
         overrides: [total_steps=1800000, eval.period=90000, checkpoint.period=450000]}
      - {name: mappo, task: mappo.yaml, seeds: 4,
         overrides: [total_steps=1800000, eval.period=90000, checkpoint.period=450000]}
      - {name: qmix, task: qmix.yaml, seeds: 2,
         overrides: [total_steps=1200000, eval.period=100000, checkpoint.period=300000]}
    ablation:
      - {cells: [medoe-Tak, medoe-T--]}
      - {cells: [medoe-Ta-, medoe-T-k, medoe--ak, medoe--a-, medoe---k, medoe----], combine: [[0, 0], [1, 1]]}
