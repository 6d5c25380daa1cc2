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

# budget=cpu: the largest study that `medoe reproduce football --budget cpu` finishes in about 2 h 30 min on an
# idle 2-core CPU, sized from `--plan` and from the attack drill's learning curve (docs/results/
# football-attack-drill: with [64, 64] networks and the paper's 8 epochs the scoring rate rises from a random
# team's 0.05 to 0.14 at 5M and 0.17 at 8M steps), never from this study's outcome. All 16 target teams
# (4 defence x 4 attack runs) x 3 arms; IPPO and MAPPO from scratch, 4 seeds each, for the curriculum's whole
# step count (both drills + fine-tuning); QMIX 2 seeds at fewer steps; the temperature claim's two ablation
# cells (medoe-Tak, medoe--ak) over all 16 teams, the other six over 2. Departures from the paper, each in the
# report's provenance table: networks [64, 64] (the paper's [256, 256, 128] train ~5x slower here). The drills now
# train at the paper's own 30M attack / 10M defence steps (issue 56: the 5M/2M drills had not learned; the rest of
# this budget is still the first study's sizing, to be re-sized from a pilot on the new drill teams), 600k fine-tuning steps (100M), 7.6M from-scratch steps (200M), 4 from-scratch
# seeds (8), evaluation on 50 episodes (100). QMIX's replay ring holds 512 episodes, not 5,000: a 500k-step run
# plays 16 updates x 32 episodes = 512 episodes, so no episode is ever evicted from either ring (the same
# replay), and the paper's 5,000-episode ring (3.7 GB per run, 4x that at a checkpoint) killed the study for
# want of memory on this 23 GB machine at QMIX's first update, before any of its results existed.
  cpu:
    sources.0.overrides: ["algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]", total_steps=10000000, eval.period=500000, checkpoint.period=1000000]
    sources.1.overrides: ["algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]", total_steps=30000000, eval.period=1000000, checkpoint.period=1000000]
    finetune.overrides: ["algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]", eval.episodes=50, total_steps=600000, eval.period=200000, checkpoint.period=200000]
    baselines:
      - {name: ippo, task: ippo.yaml, seeds: 4,
         overrides: ["algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]", eval.episodes=50, total_steps=7600000, eval.period=760000, checkpoint.period=760000]}
      - {name: mappo, task: mappo.yaml, seeds: 4,
         overrides: ["algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]", eval.episodes=50, total_steps=7600000, eval.period=760000, checkpoint.period=760000]}
      - {name: qmix, task: qmix.yaml, seeds: 2,
         overrides: ["algo.agent.hidden=[64, 64]", algo.buffer_episodes=512, eval.episodes=50, total_steps=500000, eval.period=250000, checkpoint.period=250000]}
    ablation:
      - {cells: [medoe-Tak, medoe--ak]}
      - {cells: [medoe-Ta-, medoe-T-k, medoe-T--, medoe--a-, medoe---k, medoe----], combine: [[0, 0], [1, 1]]}
