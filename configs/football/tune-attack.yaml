# The paper's tuning of IPPO on the VMAS attack drill (appendix, "Tuning information for source tasks"): 32
# random samples; entropy log-uniform in [1e-5, 1e-1], actor lr log-uniform in [1e-3, 1e-1], critic lr = 2 x
# actor's, gamma 0.999 and 8 epochs fixed. (The authors' sweep config differs: 64 samples, also n_steps and
# epochs; reference spec P18.) Host-stepped (vmas): one population of 32 runs.
#   medoe tune configs/football/tune-attack.yaml
name: tune-football-attack
env: {id: football-attack}
algo:
  name: ippo
  actor:
    kind: mlp
    hidden: [256, 256, 128]
  critic:
    kind: mlp
    hidden: [256, 256, 128]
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
total_steps: 30000000
eval: {period: 1000000, episodes: 100}
checkpoint: {period: 1000000}
sweep:
  algo.ent_coef: loguniform(1e-5, 1e-1)
  algo.lr_actor: loguniform(1e-3, 1e-1)
  algo.lr_critic: 2 * algo.lr_actor
samples: 32
sample_seed: 0
