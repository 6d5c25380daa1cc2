# MAPPO from scratch on the Chainball-11 target. The paper's table captioned "Final QMIX parameters"
# holds these MAPPO values (its two final-parameter captions are swapped; reference spec §9 P1).
name: chainball-mappo
env: {id: chainball-11}
algo:
  name: mappo
  actor: {kind: tabular}
  critic: {kind: tabular}
  n_envs: 8
  n_steps: 4
  n_epochs: 32
  n_minibatches: 1
  lr_actor: 0.004
  lr_critic: 0.008
  ent_coef: 0.04
  clip_eps: 0.1
  gamma: 0.99
  gae_lambda: 0.95
seeds: 16
total_steps: 1_000_000
eval: {period: 20_000, episodes: 100}
checkpoint: {period: 100_000, snapshots: 50}   # snapshots: exact curves (medoe analyse equilibrium)
