# QMIX from scratch on the Overcooked target with the paper's QMIX values (the table captioned "Final MAPPO
# parameters"; its captions are swapped, reference spec §9 P1): gamma 0.99, lr 3e-4, Adam eps 1e-5, reward
# standardisation, agent MLP [256, 256], 5,000 episodes, hypernetwork embedding 64, soft target updates
# tau 0.01, greedy evaluation, epsilon annealed over 1M steps. One 100-step episode per environment per
# update and one gradient step per collected episode (EPyMARL's episode runner). 16 seeds, 30M steps.
name: overcooked-qmix
env: {id: overcooked}
algo:
  name: qmix
  agent: {kind: mlp, hidden: [256, 256], init: torch}
  n_envs: 8
  n_steps: 100
  train_steps: 8
  batch_episodes: 32
  buffer_episodes: 5000
  lr: 0.0003
  adam_eps: 1.0e-5
  gamma: 0.99
  epsilon_start: 1.0
  epsilon_finish: 0.05
  epsilon_anneal_steps: 1_000_000
  eval_epsilon: 0.0
  target_update: soft
  tau: 0.01
  standardise_rewards: true
seeds: 16
total_steps: 30_000_000
eval: {period: 600_000, episodes: 100}
checkpoint: {period: 3_000_000}
