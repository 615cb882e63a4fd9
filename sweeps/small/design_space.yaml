# The main figure's design space at a scale 2 CPU cores finish (issue 8): every decomposition x
# value learning x extraction on the three MA-MuJoCo tasks and simple_spread, from the Medium tiers
# marl-recipe builds. Reduced from the paper: 2 x 64 networks (paper 4 x 512), batches of 8 x 10
# (32 x 20), 1,000 updates (500K), one alpha (1.0) and expectile (0.7) instead of a selection over
# four and two, one dataset per task (four), 3 seeds (8), 3 evaluation episodes (10). Seed 0 ran first
# (code 97f82d5); seeds 1-2 were added later by raising `seeds`, which trains only the new runs.
name: design_space
fixed: {mode: offline, hidden_dim: 64, hidden_layers: 2, batch_sequences: 8, sequence_length: 10, num_updates: 1000,
        log_every: 250, eval_every: 500, eval_episodes: 3, mixer_embed_dim: 16, hypernet_hidden_dim: 64,
        alpha: 1.0, expectile: 0.7}
grid:
  decomposition: [cen, mix, vdn, dec]
  value_learning: [td, sarsa, iql]
  extraction: [brac, awr]
zip:
  - - {task: 2ant, dataset: medium}
    - {task: 3hopper, dataset: medium}
    - {task: 6halfcheetah, dataset: medium}
    - {task: simple_spread, dataset: medium}
seeds: 3
