# A worked example on environments medoe did not write (docs/byo.md): MPE simple spread, PettingZoo's MPE simple_spread_v4 (mpe2; a ParallelEnv stepped on the host).
# Target: 4 agents cover 4 landmarks. Decomposition: two sub-teams of 2 agents, each trained on the 2-agent,
# 2-landmark spread (split up, each to a landmark, no collisions: what every pair of the target must do);
# agents 0, 1 of the target come from a team of the first drill stage, 2, 3 from a team of the second.
#   medoe curriculum run configs/mpe-pettingzoo/curriculum.yaml                 # host-stepped (~1.7k env-steps/s here): a tenth of the JaxMARL budgets, 2 seeds per baseline; 27 minutes
#   medoe report runs/mpe-pettingzoo
name: mpe-pettingzoo
agents: [agent_0, agent_1, agent_2, agent_3]
sources:
  - {name: pair-a, task: drill.yaml, team: [agent_0, agent_1], seeds: 2}
  - {name: pair-b, task: drill.yaml, team: [agent_2, agent_3], seeds: 2, seed: 2}
combine: all-pairs
classifier: {hidden: [64]}
finetune: {task: finetune.yaml, arms: [naive, bp, medoe], seeds: 1, seed: 1, kl_coef: 0.005}
baselines:
  - {name: ippo, task: ippo.yaml, seeds: 2}
  - {name: mappo, task: mappo.yaml, seeds: 2}
