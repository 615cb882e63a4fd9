# The paper's offline-to-online study at a scale 2 CPU cores finish (issue 8): simple_spread from
# its Medium tier, Mix and VDN x BRAC and AWR; offline updates, then as many updates of pure online
# training on fresh rollouts. Reduced from the paper: 2 x 64 networks, 1,500 + 1,500 updates
# (500K + 500K), 2 seeds, 3 evaluation episodes.
name: offline_to_online
fixed: {mode: offline_to_online, task: simple_spread, dataset: medium, value_learning: td, alpha: 1.0, hidden_dim: 64,
        hidden_layers: 2, batch_sequences: 8, sequence_length: 10, num_updates: 1500, online_updates: 1500, log_every: 250,
        eval_every: 500, eval_episodes: 3, mixer_embed_dim: 16, hypernet_hidden_dim: 64}
grid:
  decomposition: [mix, vdn]
  extraction: [brac, awr]
seeds: 2
