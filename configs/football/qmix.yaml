# QMIX from scratch on the VMAS football target (4 learning agents vs 4 vmas AI), with the paper's QMIX values
# for VMAS (the table captioned "Final MAPPO parameters": its two final-parameter captions are swapped,
# reference spec §9 P1): gamma 0.999, lr 3e-4, Adam eps 1e-5, reward standardisation, agent MLP [256, 256]
# (torch's init), a buffer of 5,000 episodes, hypernetwork embedding 64, soft target updates tau 0.01, greedy
# evaluation (eval epsilon 0), epsilon annealed over 14M steps. 8 seeds (the paper's QMIX runs on VMAS); the
# from-scratch budget of the other football configs (200M steps).
# As EPyMARL's episode runner trains once per episode, each update plays one episode limit (1,024 steps) in
# each of the 32 environments and takes 32 gradient steps on batches of 32 episodes.
# Memory: the ring holds 5,000 x 1,025 x (4 x 36 + 36) floats, about 3.7 GB per run in float32 (30 GB for the
# 8 runs, on the device, and as much again in every checkpoint on disk); algo.buffer_dtype=float16 halves it.
name: football-qmix
env: {id: football}
algo:
  name: qmix
  agent: {kind: mlp, hidden: [256, 256], init: torch}
  hypernet_embed: 64
  n_envs: 32
  n_steps: 1024
  train_steps: 32
  batch_episodes: 32
  buffer_episodes: 5000
  buffer_dtype: float32
  lr: 0.0003
  adam_eps: 1.0e-5
  gamma: 0.999
  epsilon_start: 1.0
  epsilon_finish: 0.05
  epsilon_anneal_steps: 14_000_000
  eval_epsilon: 0.0
  target_update: soft
  tau: 0.01
  standardise_rewards: true
seeds: 8
total_steps: 200_000_000
eval: {period: 2_000_000, episodes: 100}
checkpoint: {period: 2_000_000}
