# A small study that finishes in minutes on 2 CPU cores: tiny networks and budgets, a few design
# cells on the fast tasks (the two-step game and simple_spread's built tiers).
name: quick
fixed: {hidden_dim: 32, hidden_layers: 2, batch_sequences: 8, sequence_length: 8, num_updates: 300, log_every: 50,
        eval_every: 150, eval_episodes: 2, mixer_embed_dim: 8, hypernet_hidden_dim: 32}
grid:
  decomposition: [mix, vdn]
  extraction: [brac, awr]
zip:
  - - {task: two_step_game, dataset: uniform}
    - {task: simple_spread, dataset: expert}
seeds: 2
