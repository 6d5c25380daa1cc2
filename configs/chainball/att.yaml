# IPPO on the Chainball-11-Att drill: the sub-team that becomes target agents 3 and 4. 100k steps, 4 seeds.
#
# One epoch and lambda = 1 are what the authors' code actually trained its source teams with: its tabular
# IPPO drops the configured 16 epochs and lambda 0.95 (reference spec C1, §3.6). With the paper's stated
# 16 epochs the drills learn markedly worse in 100k steps (see `medoe bench chainball-learning`); set
# algo.n_epochs=16 algo.gae_lambda=0.95 to train them as the paper's text says. The identification of the drills
# (docs/chainball.md) supports the code's training: with 16 epochs the zoo returns fall far below the authors'
# recorded ones. The drill itself is the identified reading (`medoe env describe chainball-11-att`).
name: chainball-att
env: {id: chainball-11-att}
algo:
  name: ippo
  actor: {kind: tabular}
  critic: {kind: tabular}
  n_envs: 8
  n_steps: 4
  n_epochs: 1
  gae_lambda: 1.0
  lr_actor: 0.02
  lr_critic: 0.04
  ent_coef: 0.004
  gamma: 0.99
  clip_eps: 0.1
seeds: 4
total_steps: 100_000
eval: {period: 2_000, episodes: 100}
checkpoint: {period: 20_000}
