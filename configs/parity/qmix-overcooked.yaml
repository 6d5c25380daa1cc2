# QMIX from scratch on JaxMARL's Overcooked cramped_room, beside the IPPO parity runs (ippo-overcooked.yaml),
# with the same reward shaping (info shaped_reward, 1 -> 0 over 2.5M steps). Settings fixed before running:
# medoe's QMIX defaults (EPyMARL's: agent MLP [256, 256] with torch's init, lr 5e-4, Adam eps 1e-5, double Q,
# soft target updates tau 0.01, rewards standardised, grad norm 10, greedy evaluation), one 400-step episode
# per environment per update and one gradient step of 32 episodes per update of 8 envs (EPyMARL takes one per
# collected episode, 8x the cost; at that cost QMIX would not fit the benchmark at 1M steps),
# epsilon 1 -> 0.05 over the first 500k steps, and a 500-episode ring of float16 observations (5,000 episodes
# of 400 steps and 2 x 520 features, plus the state, would need 17 GB a run).
name: parity-qmix-overcooked
env:
  id: "medoe.examples.jaxmarl_envs:overcooked"
  layout: cramped_room
  shaping: {key: shaped_reward, anneal_steps: 2.5e6}
algo:
  name: qmix
  agent: {kind: mlp, hidden: [256, 256], init: torch}
  n_envs: 8
  train_steps: 1
  batch_episodes: 32
  buffer_episodes: 500
  buffer_dtype: float16
  epsilon_anneal_steps: 500_000
seeds: 3
total_steps: 1_000_000
eval: {period: 500_000, episodes: 32}
checkpoint: {period: 1_000_000}
log: {tensorboard: false}
