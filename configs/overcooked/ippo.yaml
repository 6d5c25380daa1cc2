# IPPO from scratch on the Overcooked target (paper Table "Final IPPO parameters", Overcooked column; the
# authors' cooking_ippo.yaml, reference spec §3.6): actor and critic MLPs [256, 128], 32 envs, n_steps 16,
# 16 epochs on one full batch, lr 4e-4 / 8e-4, entropy 8e-3. 16 seeds, 30M steps each.
# Returns are normalised by the recipe progress (1 = the dish delivered).
name: overcooked-ippo
env: {id: overcooked}
algo:
  name: ippo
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
