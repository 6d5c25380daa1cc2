# MAPPO from scratch on the Overcooked target: the authors' cooking_mappo.yaml (reference spec §3.6), the same
# values as IPPO (the paper's table captioned "Final QMIX parameters" holds them). The centralised critic
# reads the environment's 26-feature global state; env.state=agent0-obs gives the authors' critic input
# (agent 0's observation). 16 seeds, 30M steps each.
name: overcooked-mappo
env: {id: overcooked}
algo:
  name: mappo
  actor: {kind: mlp, hidden: [256, 128]}
  critic: {kind: mlp, hidden: [256, 128]}
  n_envs: 32
  n_steps: 16
  n_epochs: 16
  n_minibatches: 1
  lr_actor: 0.0004
  lr_critic: 0.0008
  ent_coef: 0.008
  clip_eps: 0.1
  gamma: 0.99
  gae_lambda: 0.95
seeds: 16
total_steps: 30_000_000
eval: {period: 600_000, episodes: 100}
checkpoint: {period: 3_000_000}
