# The 2-agent, 2-landmark spread drill: PettingZoo's MPE simple_spread_v4 (mpe2; a ParallelEnv stepped on the host), in the 4-agent world's observation layout
# (medoe/examples/mpe_spread.py). IPPO, MLPs [64, 64], 64 envs x one 25-step episode per update.
name: mpe-pettingzoo-drill
env: {id: "medoe.examples.mpe_spread:pettingzoo_spread", N: 2}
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
  experience: {size: 20000}
seeds: 2
total_steps: 100_000
eval: {period: 20_000, episodes: 32}
checkpoint: {period: 50_000}
