# IPPO from scratch on the Chainball-11 target (paper Table "Final IPPO parameters").
name: chainball-ippo
env: {id: chainball-11}
algo:
  name: ippo
  actor: {kind: tabular}
  critic: {kind: tabular}
  n_envs: 8
  n_steps: 4
  n_epochs: 16
  n_minibatches: 1
  lr_actor: 0.02
  lr_critic: 0.04
  ent_coef: 0.004
  clip_eps: 0.1
  gamma: 0.99
  gae_lambda: 0.95
seeds: 16
total_steps: 1_000_000
eval: {period: 20_000, episodes: 100}
checkpoint: {period: 100_000, snapshots: 50}   # snapshots: exact curves (medoe analyse equilibrium)
