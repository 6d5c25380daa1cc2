# IPPO from scratch on the 4-agent spread target, for the curriculum's N_tot (2 x 100k drill + 100k).
name: mpe-pettingzoo-ippo
env: {id: "medoe.examples.mpe_spread:pettingzoo_spread", N: 4}
algo:
  name: ippo
  actor: {kind: mlp, hidden: [64, 64]}
  critic: {kind: mlp, hidden: [64, 64]}
  n_envs: 64
  n_steps: 25
  n_epochs: 4
  n_minibatches: 2
  lr_actor: 0.0005
  lr_critic: 0.001
  ent_coef: 0.01
  clip_eps: 0.2
  gamma: 0.99
  gae_lambda: 0.95
seeds: 2
total_steps: 300_000
eval: {period: 50_000, episodes: 32}
checkpoint: {period: 100_000}
