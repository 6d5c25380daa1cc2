# The paper's QMIX search on the Overcooked target (appendix, "Tuning information for MAPPO and QMIX"): a grid
# -- lr in {1e-4, 3e-4, 1e-3, 3e-3}, target update in {0.01 (soft), 200 (hard)}, epsilon anneal in {1e4, 1e5,
# 1e6, 1e7} steps, gamma in {0.99, 0.999}: 64 points, the paper's "64 samples".
#   medoe tune configs/overcooked/tune-qmix.yaml
name: tune-overcooked-qmix
env: {id: overcooked}
algo:
  name: qmix
  agent:
    kind: mlp
    hidden: [256, 256]
    init: torch
  n_envs: 8
  n_steps: 100
  train_steps: 8
  batch_episodes: 32
  buffer_episodes: 5000
  lr: 0.0003
  adam_eps: 1.0e-05
  gamma: 0.99
  epsilon_start: 1.0
  epsilon_finish: 0.05
  epsilon_anneal_steps: 1000000
  eval_epsilon: 0.0
  target_update: soft
  tau: 0.01
  standardise_rewards: true
  hard_update_every: 200
total_steps: 30000000
eval: {period: 600000, episodes: 100}
checkpoint: {period: 3000000}
sweep:
  algo.lr: [0.0001, 0.0003, 0.001, 0.003]
  algo.target_update: [soft, hard]
  algo.epsilon_anneal_steps: [10000, 100000, 1000000, 10000000]
  algo.gamma: [0.99, 0.999]
