# IPPO on the Overcooked Right source task: fetch the plated salad from the pass counter and deliver it (+1).
# Both agents start in a random room each episode (spawn: random-side), as the authors' zoo trained; in the
# curriculum bob (the delivering cook) goes into the target team. The paper tuned these values on
# the Left task and reused them everywhere (Final IPPO parameters, Overcooked). 4 seeds, 3M steps each.
name: overcooked-right
env: {id: overcooked-right}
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
seeds: 4
total_steps: 3_000_000
eval: {period: 60_000, episodes: 100}
checkpoint: {period: 300_000}
