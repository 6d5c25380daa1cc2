# The paper's published numbers and claims (Fosong et al., AAMAS 2024, ../shared/paper/medoe-aamas24.tex), each
# with the section it comes from. `medoe report` puts ours beside them; a claim's `check` says how our results
# decide its verdict (medoe/report.py, `verdict`):
#   above:      arm's final return > other's (Welch 95% CI of the difference above 0)
#   above_all:  arm above each of others (those present; at least one must be)
#   not_above:  arm not above other, an equivalence claim with a margin (check.margin, its reason in
#               check.margin_reason, fixed before the data), decided only when both arms learned (each
#               arm's mean final return above the nothing-learned level 0.1 and above the mean of its own
#               first evaluation by more than the margin; else "not decided at this budget"): then
#               reproduced when the Welch 95% CI of the difference lies below +margin, contradicted when it
#               lies above 0, else inconclusive
#   below:      arm's final return < level (CI upper bound below level)
#   at_least:   arm's mean final return >= level
#   never:      no run of any of arms ends above level ("do not learn at all in any of their runs")
#   faster:     arm's mean curve reaches level (in N_tot steps) before each of others (never = infinitely late)
#   forgets:    in the forgetting study, arm's source-task return at the last snapshot < at the first
#   forgets_less: arm's source-task return at the last snapshot > other's
# Verdicts (medoe/analysis/verdicts.py): reproduced, contradicted, inconclusive, not run (an arm or study is
# absent), nothing learned at this budget, not decided at this budget. `paper`: the value the paper states,
# where it states one (else the report says "direction only").
table1:
  section: "4.3 Miscoordinated Exploration, Table 1 (Naive STC, 48 runs)"
  suboptimal: [90, 63, 54, 38, 2, 0, 2, 6, 4, 23, 54]
  pd_ne: [7, 3, 38, 27, 0, null, 0, 0, 50, 91, 58]
  pd_eps_ne: [23, 3, 38, 56, 0, null, 0, 67, 50, 91, 81]
levels: {chainball: 0.9, overcooked: 0.9, football: 0.75}
# The authors' recorded zoo returns (configs/zoo_att/*.yaml, zoo_def/*.yaml of their code: each Chainball source
# team's final 50-episode team return at 100k steps; reference spec 2.7); used to rank target tables by fit
chainball_zoo_returns:
  att: [1.60, 1.52, 1.48, 1.28]
  def: [-0.32, -0.40, -0.52, -0.52]
# The paper's budgets per stage (env steps per run, and runs), section 4.1 and the appendix; the report puts ours
# beside them
budgets:
# and the learner (networks: the appendix's actor/critic architecture; epochs: its PPO epochs, IPPO's table;
# qmix_networks: its QMIX agent; evaluation episodes: the reference code's n_eval_episodes, reference spec 7.2)
  chainball: {sources: 100000, source_seeds: 4, finetune: 1000000, finetune_runs_per_arm: 48,
              from_scratch: 1000000, from_scratch_seeds: 16, ablation_runs_per_cell: 16,
              networks: tabular, epochs: 16, eval_episodes: 100, source_eval_episodes: 50}
  overcooked: {sources: 3000000, source_seeds: 4, finetune: 10000000, finetune_runs_per_arm: 16,
               from_scratch: 30000000, from_scratch_seeds: 16, ablation_runs_per_cell: 16,
               networks: "[256, 128]", epochs: 16, qmix_networks: "agent [256, 256]", eval_episodes: 100}
  football: {sources: "10M (defence), 30M (attack)", source_seeds: 4, finetune: 100000000, finetune_runs_per_arm: 16,
             from_scratch: 200000000, from_scratch_seeds: 8, ablation_runs_per_cell: 4,
             networks: "[256, 256, 128]", epochs: 8, qmix_networks: "agent [256, 256]", eval_episodes: 100}
claims:
  - {id: cb-naive-above-scratch, env: chainball, section: "4.2 Results",
     claim: "Chainball: Naive STC converges above every from-scratch baseline",
     check: {kind: above_all, arm: naive, others: [ippo, mappo, qmix]}}
  - {id: cb-naive-short, env: chainball, section: "4.2 Results",
     claim: "Chainball: Naive STC falls short of the maximum return 1.0",
     check: {kind: below, arm: naive, level: 0.95}, paper: "short of 1.0 (Figure 3)"}
  - {id: cb-medoe-above-scratch, env: chainball, section: "6.3 MEDoE Results",
     claim: "Chainball: MEDoE significantly outperforms the from-scratch baselines",
     check: {kind: above_all, arm: medoe, others: [ippo, mappo, qmix]}}
  - {id: cb-medoe-solves, env: chainball, section: "6.3 MEDoE Results (Figure 3)",
     claim: "Chainball: MEDoE solves the task (normalised return near 1.0)",
     check: {kind: at_least, arm: medoe, level: 0.95}, paper: "near 1.0 (Figure 3)"}
  - {id: cb-medoe-beats-naive, env: chainball, section: "6.3 MEDoE Results",
     claim: "Chainball: MEDoE beats Naive STC",
     check: {kind: above, arm: medoe, other: naive}}
  - {id: cb-bp-helps, env: chainball, section: "6.3 MEDoE Results",
     claim: "Chainball: behaviour priors alone improve Naive STC",
     check: {kind: above, arm: bp, other: naive}}
  - {id: cb-medoe-beats-bp, env: chainball, section: "6.3 MEDoE Results",
     claim: "Chainball: MEDoE beats STC + BP",
     check: {kind: above, arm: medoe, other: bp}}
  - {id: cb-temperature-matters, env: chainball, section: "6.3 MEDoE Results (Figure 5a)",
     claim: "Chainball: temperature modulation is important to the highest returns",
     check: {kind: above, arm: medoe-Tak, other: medoe--ak}}
  - {id: oc-scratch-never, env: overcooked, section: "4.2 Results",
     claim: "Overcooked: IPPO and MAPPO from scratch do not learn at all in any run",
     check: {kind: never, arms: [ippo, mappo], level: 0.05}, paper: "no run learns"}
  - {id: oc-naive-above-ppo, env: overcooked, section: "4.2 Results",
     claim: "Overcooked: Naive STC outperforms IPPO and MAPPO from scratch",
     check: {kind: above_all, arm: naive, others: [ippo, mappo]}}
  - {id: oc-qmix-above-naive, env: overcooked, section: "4.2 Results",
     claim: "Overcooked: QMIX from scratch performs better than Naive STC",
     check: {kind: above, arm: qmix, other: naive}}
  - {id: oc-medoe-above-scratch, env: overcooked, section: "6.3 MEDoE Results",
     claim: "Overcooked: MEDoE significantly outperforms the from-scratch baselines",
     check: {kind: above_all, arm: medoe, others: [ippo, mappo, qmix]}}
  - {id: oc-medoe-beats-bp, env: overcooked, section: "6.3 MEDoE Results",
     claim: "Overcooked: MEDoE beats STC + BP (particularly evident here)",
     check: {kind: above, arm: medoe, other: bp}}
  - {id: oc-ent-kl-crucial, env: overcooked, section: "6.3 MEDoE Results (Figure 5b)",
     claim: "Overcooked: modulating the entropy and KL coefficients is crucial",
     check: {kind: above, arm: medoe-Tak, other: medoe-T--}}
  - {id: oc-forgetting, env: overcooked, section: "4.4 Forgetting (Figure 4)",
     claim: "Overcooked: fine-tuned agents forget their sub-task skills (Naive STC)",
     check: {kind: forgets, arm: naive}}
  - {id: oc-medoe-forgets-less, env: overcooked, section: "6.3 MEDoE Results (Figure 4)",
     claim: "Overcooked: MEDoE forgets less than STC + BP",
     check: {kind: forgets_less, arm: medoe, other: bp}}
  - {id: fb-curriculum-faster, env: football, section: "4.2 Results",
     claim: "VMAS: a sub-task curriculum solves the task in fewer steps than from-scratch methods",
     check: {kind: faster, arm: naive, others: [ippo, mappo, qmix]}}
  - {id: fb-medoe-no-better, env: football, section: "6.3 MEDoE Results",
     claim: "VMAS: MEDoE does not improve on Naive STC",
     check: {kind: not_above, arm: medoe, other: naive, margin: 0.05,
             margin_reason: "a twentieth of the normalised return's range: below it a difference in final scoring
               rate is smaller than 100 evaluation episodes resolve for one run (binomial SE up to 0.05);
               declared 2026-12-23, before any football fine-tuning run of the jax backend"}}
  - {id: fb-temperature-hurts, env: football, section: "6.3 MEDoE Results (Figure 5c)",
     claim: "VMAS: temperature modulation hurts",
     check: {kind: above, arm: medoe--ak, other: medoe-Tak}}
