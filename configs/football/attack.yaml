# IPPO on the VMAS football attack drill (LF, RF vs 2 AI defenders; a source task of the curriculum, tuned in
# the paper): the paper's "Final IPPO parameters" (VMAS); 30M steps, as the authors' zoo notes
# ("att 0.81 @ 30M"). 4 seeds per source task, as in the paper.
name: football-attack
env: {id: football-attack}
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
total_steps: 30_000_000
eval: {period: 1_000_000, episodes: 100}
checkpoint: {period: 1_000_000}
