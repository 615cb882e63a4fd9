# The paper's discrete control at a scale 2 CPU cores finish (issue 8): the four decompositions on
# the SMAX maps named after the paper's (3m and 2s3z Good and Medium, terran_5_vs_5 and zerg_5_vs_5
# Replay), from the tiers marl-recipe builds (`pip install -e '.[smax]'`). TD with AWR. Reduced from
# the paper: 2 x 64 networks, batches of 8 x 10, 1,500 updates (1M), 2 seeds, 3 evaluation episodes.
name: discrete
fixed: {mode: offline, value_learning: td, extraction: awr, alpha: 1.0, hidden_dim: 64, hidden_layers: 2, batch_sequences: 8,
        sequence_length: 10, num_updates: 1500, log_every: 250, eval_every: 750, eval_episodes: 3, mixer_embed_dim: 16,
        hypernet_hidden_dim: 64}
grid:
  decomposition: [cen, mix, vdn, dec]
zip:
  - - {task: 3m, dataset: good}
    - {task: 3m, dataset: medium}
    - {task: 2s3z, dataset: good}
    - {task: 2s3z, dataset: medium}
    - {task: terran_5_vs_5, dataset: replay}
    - {task: zerg_5_vs_5, dataset: replay}
seeds: 2
