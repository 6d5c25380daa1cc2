# The paper's QMIX search on the Chainball target (appendix, "Tuning information for MAPPO and QMIX"): a grid --
# lr in {1, 2, 4, 8} x {1e-5, 1e-4, 1e-3, 1e-2}, target update in {0.01 (soft, tau), 200 (hard, every 200
# gradient steps)}, epsilon anneal in {1e4, 3e4, 1e5, 3e5} steps, gamma in {0.99, 0.999}: 16 x 2 x 4 x 2 = 256
# points, the paper's "256 samples". Soft and hard target updates are two populations. The paper's values (in
# the table captioned "Final MAPPO parameters", spec P1): lr 1e-2, soft 0.01, anneal 30M -- outside its own
# grid --, gamma 0.999.
#   medoe tune configs/chainball/tune-qmix.yaml
name: tune-chainball-qmix
env: {id: chainball-11}
algo:
  name: qmix
  agent:
    kind: mlp
    hidden: [256, 256]
    init: torch
  n_envs: 8
  n_steps: 90
  train_steps: 8
  batch_episodes: 32
  buffer_episodes: 5000
  lr: 0.01
  adam_eps: 1.0e-05
  gamma: 0.999
  epsilon_start: 1.0
  epsilon_finish: 0.05
  epsilon_anneal_steps: 30000000
  eval_epsilon: 0.0
  target_update: soft
  tau: 0.01
  standardise_rewards: true
  hard_update_every: 200
total_steps: 1000000
eval: {period: 20000, episodes: 100}
checkpoint: {period: 100000}
sweep:
  algo.lr: [1e-05, 2e-05, 4e-05, 8e-05, 0.0001, 0.0002, 0.0004, 0.0008, 0.001, 0.002, 0.004, 0.008, 0.01, 0.02, 0.04, 0.08]
  algo.target_update: [soft, hard]
  algo.epsilon_anneal_steps: [10000, 30000, 100000, 300000]
  algo.gamma: [0.99, 0.999]
