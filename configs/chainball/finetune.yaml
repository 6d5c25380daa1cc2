# Fine-tuning on the Chainball-11 target (paper Table "Final IPPO parameters", used by Naive STC, STC + BP
# and MEDoE): 16 epochs, lambda 0.95, as the authors' fine-tuning really ran (reference spec §3.6). The
# arms' own coefficients (kappa, boosts) come from the curriculum's `finetune.arms`.
name: chainball-finetune
env: {id: chainball-11}
algo:
  name: ippo
  actor: {kind: tabular}
  critic: {kind: tabular}
  n_envs: 8
  n_steps: 4
  n_epochs: 16
  n_minibatches: 1
  lr_actor: 0.02
  lr_critic: 0.04
  ent_coef: 0.004
  clip_eps: 0.1
  gamma: 0.99
  gae_lambda: 0.95
total_steps: 1_000_000
eval: {period: 20_000, episodes: 100}
checkpoint: {period: 100_000, snapshots: 50}   # snapshots: exact curves (medoe analyse equilibrium)
