# QMIX from scratch on MPE simple spread v3 (3 agents), beside the IPPO parity runs (ippo-mpe.yaml). Settings
# fixed before running: medoe's QMIX defaults (EPyMARL's: agent MLP [256, 256] with torch's init, lr 5e-4,
# Adam eps 1e-5, double Q, soft target updates tau 0.01, rewards standardised, grad norm 10, greedy
# evaluation), one 26-step episode per environment per update and one gradient step of 32 episodes per
# update of 8 envs (EPyMARL takes one per collected episode, 8x the cost, which would not fit the benchmark),
# a 5,000-episode ring, epsilon 1 -> 0.05 over the first 100k steps, 1M steps.
name: parity-qmix-mpe
env:
  id: "jaxmarl:make"
  env_id: MPE_simple_spread_v3
algo:
  name: qmix
  agent: {kind: mlp, hidden: [256, 256], init: torch}
  n_envs: 8
  train_steps: 1
  batch_episodes: 32
  buffer_episodes: 5000
  epsilon_anneal_steps: 100_000
seeds: 3
total_steps: 1_000_000
eval: {period: 500_000, episodes: 32}
checkpoint: {period: 1_000_000}
log: {tensorboard: false}
