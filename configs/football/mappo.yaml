# MAPPO from scratch on the VMAS football target. The paper's table captioned "Final QMIX parameters" holds
# these MAPPO values (its two final-parameter captions are swapped; reference spec §9 P1); 200M steps.
name: football-mappo
env: {id: football}
algo:
  name: mappo
  actor: {kind: mlp, hidden: [256, 256, 128]}
  critic: {kind: mlp, hidden: [256, 256, 128]}
  n_envs: 256
  n_steps: 64
  n_epochs: 8
  n_minibatches: 1
  lr_actor: 0.0004
  lr_critic: 0.0008
  ent_coef: 0.0004
  clip_eps: 0.1
  gamma: 0.999
  gae_lambda: 0.95
seeds: 16
total_steps: 200_000_000
eval: {period: 2_000_000, episodes: 100}
checkpoint: {period: 2_000_000}
