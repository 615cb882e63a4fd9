# The design space at ten times the horizon (issue 28, item 2): sweeps/small/design_space_v2.yaml's
# cells on the three MA-MuJoCo tasks' version-2 medium tiers, 10,000 updates (2% of the paper's
# 500K; design_space_v2: 1,000), with two alphas and, for IQL, two expectiles, so that "best over
# hyperparameters" selects as the paper does (its four alphas: sweeps/figure_main.yaml).
# 3 tasks x 4 decompositions x 2 extractions x 2 alphas x (TD + SARSA + IQL x 2 expectiles) x 3 seeds
# = 576 runs, 5.76M updates. Sizing, from issue 25's speed (README, Speed: packed 2 x 64 runs give
# 172-264 run-updates/s on one AVX2 core): about 4 h of the 2 cores, packs of 16 on each core
# (`pack: auto`), 4 evaluations of 3 episodes per run. Medium only: another tier would double it.
# Issue 40: seeds 3..8 until each configuration's ranking of the decompositions is resolved (or a
# tie within 0.01): the 576 runs of seeds 0-2 are kept, and only unresolved configurations get
# seeds 3-7 (576..1536 runs; at seeds 0-2, 17 of the 18 configurations were unresolved). Run it as
# two drivers side by side, one per core: `recipe sweep run sweeps/small/design_space_10x.yaml --executor serial`.
name: design_space_10x
fixed: {mode: offline, dataset: medium, hidden_dim: 64, hidden_layers: 2, batch_sequences: 8, sequence_length: 10,
        num_updates: 10000, log_every: 500, eval_every: 2500, eval_episodes: 3, mixer_embed_dim: 16, hypernet_hidden_dim: 64}
grid:
  task: [6halfcheetah, 2ant, 3hopper]
  decomposition: [cen, mix, vdn, dec]
  value_learning: [td, sarsa, iql]
  extraction: [brac, awr]
  alpha: [0.3, 1.0]
conditional:
  - when: {value_learning: iql}
    grid: {expectile: [0.7, 0.9]}
seeds: {min: 3, max: 8, until_resolved: {axis: decomposition, within: [task, value_learning, extraction]}}
