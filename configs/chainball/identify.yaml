# Identification of the unpublished Chainball drill tables: `medoe bench chainball-identify`.
#
# The paper (appendix C) and the authors' code leave the Att / Def drills only partly specified (reference
# spec §2.6-§2.7, §9 P2): which live drill states share the target's optimum and which must differ, the
# terminal states (appendix: s_att = s_def = 6; main text: Att s < 7, Def s > 5), the kick-off states, and
# how the zoo agents were trained. Every combination of the factors below is a candidate: a set of overrides
# of the two drill stages of `curriculum.yaml` (written out as a curriculum file per candidate, so anyone can
# rerun one with `medoe curriculum run`). Each candidate is measured, per table seed and profile, on what was
# published -- never on MEDoE, whose result is what the identification is for:
#   (a) the drills' final team returns against the authors' recorded zoo returns;
#   (b) the paper's Table 1 (Naive STC, % sub-optimal per state) against the final policies of our `naive`
#       and of our `bp` arm (the authors' sweeps ran "Naive STC" as Naive STC + BP: reference spec §4.6);
#   (c) that arm's final return against "above every from-scratch baseline, short of 1.0" (paper §3.3).
curriculum: curriculum.yaml
table_seeds: [1, 2, 3]
profiles: [paper, reference]
source_seeds: 16             # teams per drill and table seed: all of them for (a), the first 4 x 4 paired
pairs: 4                     # teams of each drill paired all-pairs for fine-tuning: 16 target teams
finetune_arms: [naive, bp]
finetune_seeds: 1            # per target team and table seed: 16 runs per arm, 48 over three table seeds
baselines: [ippo, mappo]     # from scratch, for (c) (QMIX is left out here: see the docs)
# (c)'s "short of 1.0": the arm's final normalised return must stay below this
short_of: 0.95
# what every candidate's curriculum gets on top (evaluation: 5 MC evaluations and 10 snapshots for exact curves)
curriculum_overrides:
  - "finetune.overrides=[eval.period=200000, checkpoint.snapshots=10]"
# no experience buffers in the zoo: no arm here uses a DoE classifier
source_overrides: [algo.experience.size=0]
# configs/zoo_att/*.yaml and configs/zoo_def/*.yaml of the authors' code: each source team's final
# 50-episode team return at 100k steps (reference spec §2.7)
recorded_zoo_returns:
  att: [1.60, 1.52, 1.48, 1.28]
  def: [-0.32, -0.40, -0.52, -0.52]
# The factors. A value is a list of overrides for both drill stages, or {att: [...], def: [...]}.
factors:
  reading:                   # the drills' optimum on live states outside the stated overlap (Def 1-4, Att 8-11)
    differ: [env.outside_overlap=differ]             # "each agent must learn actions different to ..."
    independent: [env.outside_overlap=independent]   # drawn without regard to the target's
    share: [env.outside_overlap=share]               # the target's on every live drill state
  terminals:
    appendix:                                        # s_att = s_def = 6: Att s < 6, Def s > 6 terminal
      att: ["env.terminal_states=[0, 1, 2, 3, 4, 5]"]
      def: ["env.terminal_states=[7, 8, 9, 10, 11, 12]"]
    main:                                            # main text: Att s < 7, Def s > 5 terminal
      att: ["env.terminal_states=[0, 1, 2, 3, 4, 5, 6]"]
      def: ["env.terminal_states=[6, 7, 8, 9, 10, 11, 12]"]
  spawns:                                            # Att / Def kick-off states that fit the zoo (§2.7)
    "9-3": {att: [env.spawn=9], def: [env.spawn=3]}
    "10-3": {att: [env.spawn=10], def: [env.spawn=3]}
    "9-4": {att: [env.spawn=9], def: [env.spawn=4]}
  training:                  # how the zoo agents were trained (how deterministic they come out)
    code: [algo.n_epochs=1, algo.gae_lambda=1.0]     # what the authors' code ran (reference C1)
    paper: [algo.n_epochs=16, algo.gae_lambda=0.95]  # what the paper's text says
