# The paper's tuning of IPPO on the Overcooked Left source task (appendix, "Tuning information for source tasks"):
# 64 random samples, one seed each; entropy log-uniform in [1e-5, 1e-2], actor lr log-uniform in [1e-5, 1e-2],
# critic lr = 2 x actor's, gamma in {0.99, 0.999}, PPO epochs in {2, 4, 8, 16} (one population per value).
# The paper's winner ("Final IPPO parameters"): entropy 0.008, lr 4e-4 / 8e-4, gamma 0.99, 16 epochs.
#   medoe tune configs/overcooked/tune-left.yaml                 # paper budget (3M steps per sample)
#   medoe tune configs/overcooked/tune-left.yaml samples=16 total_steps=300_000 eval.period=30_000   # a laptop
name: tune-overcooked-left
env: {id: overcooked-left}
algo:
  name: ippo
  actor:
    kind: mlp
    hidden: [256, 128]
  critic:
    kind: mlp
    hidden: [256, 128]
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
total_steps: 3000000
eval: {period: 60000, episodes: 100}
checkpoint: {period: 300000}
sweep:
  algo.ent_coef: loguniform(1e-5, 1e-2)
  algo.lr_actor: loguniform(1e-5, 1e-2)
  algo.lr_critic: 2 * algo.lr_actor
  algo.gamma: choice([0.99, 0.999])
  algo.n_epochs: choice([2, 4, 8, 16])
samples: 64
sample_seed: 0
