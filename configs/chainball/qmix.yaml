# QMIX from scratch on the Chainball-11 target, with the paper's QMIX values (the table captioned "Final
# MAPPO parameters": its two final-parameter captions are swapped, reference spec §9 P1): gamma 0.999,
# lr 1e-2, Adam eps 1e-5, reward standardisation, agent MLP [256, 256], a buffer of 5,000 episodes,
# hypernetwork embedding 64, soft target updates tau 0.01, greedy evaluation, epsilon annealed over 30M steps.
# The 30M is the table's value; the paper's own tuning grid for Chainball was {10k, 30k, 100k, 300k}, so 30k
# may be meant: try algo.epsilon_anneal_steps=30000.
# As EPyMARL's episode runner trains once per episode, each update collects one 90-step episode in each of
# the 8 environments and takes 8 gradient steps on batches of 32 episodes.
name: chainball-qmix
env: {id: chainball-11}
algo:
  name: qmix
  agent: {kind: mlp, hidden: [256, 256], init: torch}
  n_envs: 8
  n_steps: 90
  train_steps: 8
  batch_episodes: 32
  buffer_episodes: 5000
  lr: 0.01
  adam_eps: 1.0e-5
  gamma: 0.999
  epsilon_start: 1.0
  epsilon_finish: 0.05
  epsilon_anneal_steps: 30_000_000
  eval_epsilon: 0.0
  target_update: soft
  tau: 0.01
  standardise_rewards: true
seeds: 16
total_steps: 1_000_000
eval: {period: 20_000, episodes: 100}
checkpoint: {period: 100_000}
