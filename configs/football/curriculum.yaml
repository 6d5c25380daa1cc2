# The paper's VMAS football study: defence-drill teams (LB, RB vs 2 AI attackers in blue's half) and
# attack-drill teams (LF, RF vs 2 AI defenders), 4 seeds each; every defence team x every attack team makes
# a target team (4 x 4 = 16), whose LB, RB come from the defence run and LF, RF from the attack run; each
# is fine-tuned with Naive STC, STC + BP and MEDoE (1 seed, as the reference code's 16 pairings x seed 1);
# IPPO, MAPPO and QMIX from scratch, 8 seeds each (the paper; the reference configs say 16).
# Budgets (reference spec 7.3): attack 30M ("att 0.81 @ 30M"), defence 10M ("def -0.01 @ 10M"), fine-tuning
# 100M, from scratch 200M: thousands of GPU hours at the paper's settings.
#   medoe curriculum run configs/football/curriculum.yaml                 # the paper's budgets
#   medoe curriculum run configs/football/curriculum.yaml budget=quick    # under an hour on a laptop CPU
#   medoe curriculum run configs/football/curriculum.yaml 'task_overrides=[device=gpu]'
# Observations use the role-aligned layout (env.obs_layout: roles): a slot per role, zeros where a role is
# absent, so drill and target observations have the same size (36) and meaning; no padding is declared.
name: football
profile: paper
agents: [LB, RB, LF, RF]
sources:
  - {name: defence, task: defence.yaml, team: [LB, RB], seeds: 4}
  - {name: attack, task: attack.yaml, team: [LF, RF], seeds: 4}
combine: all-pairs
classifier: {hidden: [128]}
finetune:
  task: finetune.yaml
  arms: [naive, bp, medoe]
  seeds: 1
  seed: 1
  kl_coef: 0.005
baselines:
  - {name: ippo, task: ippo.yaml, seeds: 8}
  - {name: mappo, task: mappo.yaml, seeds: 8}
  - {name: qmix, task: qmix.yaml, seeds: 8}

# budget=quick: the same study shrunk to run in about an hour on a 2-core CPU without a GPU. The paper's
# networks and epochs ([256, 256, 128] x 8 epochs) train at ~900 env-steps/s on such a machine, so the quick
# budget also uses smaller networks ([64, 64]) and 2 epochs (256 envs x 64 steps per update, as the paper):
# 2 teams per drill of 1M steps (2 x 2 = 4 target teams x 3 arms, fine-tuned for 1M), IPPO and MAPPO from
# scratch with 2 seeds for the curriculum's whole step count (3M, sub-task steps included); QMIX left out
# (it trains once per 1,024-step episode). Evaluation: 32 episodes, 6 times per stage.
budgets:
  quick:
    task_overrides: ["algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]", "algo.n_epochs=2",
                     "eval.episodes=32", "checkpoint.period=500000"]
    sources.0.seeds: 2
    sources.0.overrides: [total_steps=1000000, eval.period=200000]
    sources.1.seeds: 2
    sources.1.overrides: [total_steps=1000000, eval.period=200000]
    finetune.overrides: [total_steps=1000000, eval.period=200000]
    baselines:
      - {name: ippo, task: ippo.yaml, seeds: 2, overrides: [total_steps=3000000, eval.period=500000]}
      - {name: mappo, task: mappo.yaml, seeds: 2, overrides: [total_steps=3000000, eval.period=500000]}

# budget=cpu: the football study on a 2-core CPU, sized without comparing arms (issue 56):
# * drills at the authors' own budgets: defence 10M, attack 30M steps per run ([64, 64] x 8 epochs; the 5M / 2M
#   drills of the first study had not learned: docs/results/football-drills);
# * fine-tuning 4M steps, from a pilot of Naive STC alone on two pre-declared pairings (defence s0 + attack s0,
#   s1 + s1), 12M steps (docs/results/football-drills/README.md, "The fine-tuning pilot"): their mean rose from
#   0.65 at its first evaluation through 0.75 at 0.5M to 0.82 at 3M, and every evaluation from 3M to 12M lay
#   within 0.77-0.87 (mean 0.83): flat from about 3M, so 4M;
# * IPPO and MAPPO from scratch, 4 seeds each, for the curriculum's whole step count N_tot = 10M + 30M + 4M;
#   QMIX 2 seeds at fewer steps (it trains once per 1,024-step episode);
# * the temperature claim's two ablation cells (medoe-Tak, medoe--ak) over all 16 teams, the other six over 2.
# Departures from the paper, each in the report's provenance table: networks [64, 64] (the paper's
# [256, 256, 128] train ~5x slower here), 4M fine-tuning steps (100M), 44M from-scratch steps (200M), 4
# from-scratch seeds (8), evaluation on 50 episodes (100). QMIX's replay ring holds 512 episodes, not 5,000: a
# 500k-step run plays 16 updates x 32 episodes = 512 episodes, so no episode is ever evicted from either ring
# (the same replay), and the paper's 5,000-episode ring (3.7 GB per run, 4x that at a checkpoint) killed the
# first study for want of memory on this 23 GB machine at QMIX's first update.
  cpu:
    sources.0.overrides: ["algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]", total_steps=10000000, eval.period=500000, checkpoint.period=1000000]
    sources.1.overrides: ["algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]", total_steps=30000000, eval.period=1000000, checkpoint.period=1000000]
    finetune.overrides: ["algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]", eval.episodes=50, total_steps=4000000, eval.period=500000, checkpoint.period=500000]
    baselines:
      - {name: ippo, task: ippo.yaml, seeds: 4,
         overrides: ["algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]", eval.episodes=50, total_steps=44000000, eval.period=2200000, checkpoint.period=1100000]}
      - {name: mappo, task: mappo.yaml, seeds: 4,
         overrides: ["algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]", eval.episodes=50, total_steps=44000000, eval.period=2200000, checkpoint.period=1100000]}
      - {name: qmix, task: qmix.yaml, seeds: 2,
         overrides: ["algo.agent.hidden=[64, 64]", algo.buffer_episodes=512, eval.episodes=50, total_steps=500000, eval.period=250000, checkpoint.period=250000]}
    ablation:
      - {cells: [medoe-Tak, medoe--ak]}
      - {cells: [medoe-Ta-, medoe-T-k, medoe-T--, medoe--a-, medoe---k, medoe----], combine: [[0, 0], [1, 1]]}
