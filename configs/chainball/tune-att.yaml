# The paper's tuning of IPPO on the Chainball-Att drill (appendix, "Tuning information for source tasks"):
# 256 random samples, one seed each, 100k steps; entropy coefficient log-uniform in [1e-5, 1e-2], actor learning
# rate log-uniform in [1e-4, 1], critic learning rate = 2 x actor's, gamma in {0.99, 0.999}, PPO epochs in
# {4, 8, 16, 32}. The winner was reused for the Def drill, the fine-tuning and IPPO from scratch (paper's "Final
# IPPO parameters": entropy 0.004, lr 0.02 / 0.04, gamma 0.99, 16 epochs).
#   medoe tune configs/chainball/tune-att.yaml
# Epochs change the compiled program: one population per value (4 here), the rest vary inside each.
# The search trains as the paper's text says (lambda 0.95, the sampled epochs); the authors' code trained its
# source tasks with 1 epoch and lambda 1 whatever the config said (reference C1), so its epochs dimension had no
# effect: add algo.gae_lambda=1.0 and drop the epochs dimension to search as the code did.
name: tune-chainball-att
env: {id: chainball-11-att}
algo:
  name: ippo
  actor: {kind: tabular}
  critic: {kind: tabular}
  n_envs: 8
  n_steps: 4
  gae_lambda: 0.95
  clip_eps: 0.1
sweep:
  algo.ent_coef: loguniform(1e-5, 1e-2)
  algo.lr_actor: loguniform(1e-4, 1)
  algo.lr_critic: 2 * algo.lr_actor
  algo.gamma: choice([0.99, 0.999])
  algo.n_epochs: choice([4, 8, 16, 32])
samples: 256
sample_seed: 0
seed: 0
total_steps: 100_000
eval: {period: 5_000, episodes: 100}
checkpoint: {period: 50_000}
