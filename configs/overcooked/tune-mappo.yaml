# The paper's MAPPO search on the Overcooked target (appendix, "Tuning information for MAPPO and QMIX"): 64
# random samples; entropy log-uniform in [1e-5, 1e-2], actor lr log-uniform in [1e-5, 1e-2], critic lr = 2 x
# actor's, gamma in {0.99, 0.999}, PPO epochs in {2, 4, 8, 16}.
#   medoe tune configs/overcooked/tune-mappo.yaml
name: tune-overcooked-mappo
env: {id: overcooked}
algo:
  name: mappo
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
total_steps: 30000000
eval: {period: 600000, episodes: 100}
checkpoint: {period: 3000000}
sweep:
  algo.ent_coef: loguniform(1e-5, 1e-2)
  algo.lr_actor: loguniform(1e-5, 1e-2)
  algo.lr_critic: 2 * algo.lr_actor
  algo.gamma: choice([0.99, 0.999])
  algo.n_epochs: choice([2, 4, 8, 16])
samples: 64
sample_seed: 0
