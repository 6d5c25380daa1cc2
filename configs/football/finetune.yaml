# Fine-tuning on the VMAS football target (LB, RB, LF, RF vs 4 vmas AI) from zoo teams: Naive STC, STC + BP
# and MEDoE, with the paper's "Final IPPO parameters" (VMAS column) and the reference code's target budget
# (train_100m: 100M steps per run).
name: football-finetune
env: {id: football}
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
seeds: 1
total_steps: 100_000_000
eval: {period: 2_000_000, episodes: 100}
checkpoint: {period: 2_000_000}
