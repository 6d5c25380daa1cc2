# IPPO from scratch on the VMAS football target (4 learning agents vs 4 vmas AI). The paper's table "Final
# IPPO parameters" (VMAS column); the reference code's budget for from-scratch runs (200M steps).
name: football-ippo
env: {id: football}
algo:
  name: ippo
  actor: {kind: mlp, hidden: [256, 256, 128]}
  critic: {kind: mlp, hidden: [256, 256, 128]}
  n_envs: 256
  n_steps: 64
  n_epochs: 8
  n_minibatches: 1
  lr_actor: 0.004
  lr_critic: 0.008
  ent_coef: 0.004
  clip_eps: 0.1
  gamma: 0.999
  gae_lambda: 0.95
seeds: 16
total_steps: 200_000_000
eval: {period: 2_000_000, episodes: 100}
checkpoint: {period: 2_000_000}
