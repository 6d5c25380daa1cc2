# IPPO at the settings JaxMARL publishes for its feed-forward Overcooked baseline
# (baselines/IPPO/config/ippo_ff_overcooked.yaml and the network in ippo_ff_overcooked.py), on cramped_room:
# the facts of that config written in our fields; nothing of its code. `medoe bench parity` runs it.
name: parity-ippo-overcooked
env:
  id: "medoe.examples.jaxmarl_envs:overcooked"
  layout: cramped_room                       # ENV_KWARGS.layout (the published file names coord_ring)
  shaping: {key: shaped_reward, anneal_steps: 2.5e6}   # REW_SHAPING_HORIZON: info shaped_reward, 1 -> 0
algo:
  name: ippo
  share_parameters: true                     # one actor-critic for both cooks, no agent id
  activation: tanh                           # ACTIVATION
  actor: {kind: mlp, hidden: [64, 64], hidden_gain: 1.4142135623730951, output_gain: 0.01}
  critic: {kind: mlp, hidden: [64, 64], hidden_gain: 1.4142135623730951, output_gain: 1.0}
  n_envs: 16                                 # NUM_ENVS
  n_steps: 128                               # NUM_STEPS
  n_epochs: 4                                # UPDATE_EPOCHS
  n_minibatches: 4                           # NUM_MINIBATCHES
  lr_actor: 2.5e-4                           # LR (one Adam, eps 1e-5, for the whole network)
  lr_critic: 2.5e-4
  adam_eps: 1.0e-5
  anneal_lr: linear                          # ANNEAL_LR: 1 - update / updates
  max_grad_norm: 0.5                         # MAX_GRAD_NORM, over the whole network
  gamma: 0.99                                # GAMMA
  gae_lambda: 0.95                           # GAE_LAMBDA
  clip_eps: 0.2                              # CLIP_EPS (ratio and value)
  ent_coef: 0.01                             # ENT_COEF
  vf_coef: 0.5                               # VF_COEF, times 0.5 * squared error
  clip_value: true
  critic_target: lambda                      # targets = advantages + values
  normalize_advantages: true
  advantage_norm: minibatch                  # per minibatch, all agents pooled
seeds: 3
total_steps: 5_000_000                       # TOTAL_TIMESTEPS (the bench runs 1M and 5M)
eval: {period: 500_000, episodes: 32}
checkpoint: {period: 1_000_000}
log: {tensorboard: false}
