# A worked example on environments medoe did not write (docs/byo.md): MPE simple spread, JaxMARL's SimpleSpreadMPE (a JAX MultiAgentEnv, trained inside the compiled loop).
# Target: 4 agents cover 4 landmarks. Decomposition: two sub-teams of 2 agents, each trained on the 2-agent,
# 2-landmark spread (split up, each to a landmark, no collisions: what every pair of the target must do);
# agents 0, 1 of the target come from a team of the first drill stage, 2, 3 from a team of the second.
#   medoe curriculum run configs/mpe/curriculum.yaml                 # 10 minutes on a 2-core CPU
#   medoe report runs/mpe
name: mpe
agents: [agent_0, agent_1, agent_2, agent_3]
sources:
  - {name: pair-a, task: drill.yaml, team: [agent_0, agent_1], seeds: 2}
  - {name: pair-b, task: drill.yaml, team: [agent_2, agent_3], seeds: 2, seed: 2}
combine: all-pairs
classifier: {hidden: [64]}
finetune: {task: finetune.yaml, arms: [naive, bp, medoe], seeds: 1, seed: 1, kl_coef: 0.005}
baselines:
  - {name: ippo, task: ippo.yaml, seeds: 3}
  - {name: mappo, task: mappo.yaml, seeds: 3}
