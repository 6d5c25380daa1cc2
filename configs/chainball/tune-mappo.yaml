# The paper's MAPPO search on the Chainball target (appendix, "Tuning information for MAPPO and QMIX"): 256
# random samples, one seed each, in the target task; entropy log-uniform in [1e-5, 1e-2], actor lr log-uniform
# in [1e-4, 1], critic lr = 2 x actor's, gamma in {0.99, 0.999}, PPO epochs in {4, 8, 16, 32}. The paper chose
# by hand from final return and AUC; `medoe tune --metric auc` or `final` scores the same quantities.
# Its values (in the table captioned "Final QMIX parameters": the captions are swapped, spec P1): entropy
# 0.04 -- outside its own range -- lr 4e-3 / 8e-3, gamma 0.99, 32 epochs.
#   medoe tune configs/chainball/tune-mappo.yaml
name: tune-chainball-mappo
env: {id: chainball-11}
algo:
  name: mappo
  actor: {kind: tabular}
  critic: {kind: tabular}
  n_envs: 8
  n_steps: 4
  n_epochs: 32
  n_minibatches: 1
  lr_actor: 0.004
  lr_critic: 0.008
  ent_coef: 0.04
  clip_eps: 0.1
  gamma: 0.99
  gae_lambda: 0.95
total_steps: 1000000
eval: {period: 20000, episodes: 100}
checkpoint: {period: 100000}
sweep:
  algo.ent_coef: loguniform(1e-5, 1e-2)
  algo.lr_actor: loguniform(1e-4, 1)
  algo.lr_critic: 2 * algo.lr_actor
  algo.gamma: choice([0.99, 0.999])
  algo.n_epochs: choice([4, 8, 16, 32])
samples: 256
sample_seed: 0
