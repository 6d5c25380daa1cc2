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
