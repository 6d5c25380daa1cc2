# The README's first job: 16 runs of tabular IPPO on the Chainball-11-Att drill (as configs/chainball/att.yaml),
# 100k steps each; well under a minute on a laptop.
name: quickstart
env: {id: chainball-11-att}
algo:
  name: ippo
  actor: {kind: tabular}
  critic: {kind: tabular}
  n_epochs: 1
  gae_lambda: 1.0
seeds: 16
total_steps: 100_000
eval: {period: 10_000, episodes: 100}
checkpoint: {period: 50_000}
