# Fine-tuning on the Overcooked target from zoo teams (Naive STC, STC + BP, MEDoE): the target's IPPO values
# (paper Table "Final IPPO parameters", Overcooked column), 10M steps per run. Snapshots of the acting
# parameters every 1% of the budget feed the forgetting study (`medoe forgetting`).
name: overcooked-finetune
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
seeds: 1
total_steps: 10_000_000
eval: {period: 200_000, episodes: 100}
checkpoint: {period: 1_000_000, snapshots: 100}
