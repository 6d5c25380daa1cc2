# IPPO on the VMAS football defence drill (LB, RB vs 2 AI attackers in blue's half): the paper's "Final IPPO
# parameters" (VMAS); 10M steps, as the authors' zoo notes ("def -0.01 @ 10M"). 4 seeds per source task.
name: football-defence
env: {id: football-defence}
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
seeds: 4
total_steps: 10_000_000
eval: {period: 1_000_000, episodes: 100}
checkpoint: {period: 1_000_000}
