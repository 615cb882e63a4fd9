# sweeps/small/design_space.yaml's settings on the version-2 built tiers (issue 15): real behaviour
# policies (expert >= 2500 on 6halfcheetah and 3hopper, >= 2000 on 2ant), ~1M transitions per tier, medium_replay = the training
# run's own replay. The zip holds the tasks whose tiers are version 2 so far; as the others land,
# add them here and `recipe sweep run` trains only their new runs. Run ids equal design_space's
# (same configs), so this study has its own store: results/design_space_v2.
name: design_space_v2
fixed: {mode: offline, hidden_dim: 64, hidden_layers: 2, batch_sequences: 8, sequence_length: 10, num_updates: 1000,
        log_every: 250, eval_every: 500, eval_episodes: 3, mixer_embed_dim: 16, hypernet_hidden_dim: 64,
        alpha: 1.0, expectile: 0.7}
grid:
  decomposition: [cen, mix, vdn, dec]
  value_learning: [td, sarsa, iql]
  extraction: [brac, awr]
zip:
  - - {task: 6halfcheetah, dataset: medium}
    - {task: 2ant, dataset: medium}
    - {task: 3hopper, dataset: medium}
seeds: 3
