# The paper's MAPPO search on the VMAS 4v4 target (appendix, "Tuning information for MAPPO and QMIX"): 32
# random samples; entropy log-uniform in [3e-5, 1e-2], actor lr log-uniform in [1e-5, 1e-3], critic lr = 2 x
# actor's, gamma 0.999, 8 epochs. (The authors' config has the lr and entropy ranges swapped; spec P18.)
#   medoe tune configs/football/tune-mappo.yaml
name: tune-football-mappo
env: {id: football}
algo:
  name: mappo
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
  lr_actor: 0.0004
  lr_critic: 0.0008
  ent_coef: 0.0004
  clip_eps: 0.1
  gamma: 0.999
  gae_lambda: 0.95
total_steps: 200000000
eval: {period: 2000000, episodes: 100}
checkpoint: {period: 2000000}
sweep:
  algo.ent_coef: loguniform(3e-5, 1e-2)
  algo.lr_actor: loguniform(1e-5, 1e-3)
  algo.lr_critic: 2 * algo.lr_actor
samples: 32
sample_seed: 0
