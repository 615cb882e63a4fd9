# Does a trained mixer diverge later? (issue 8) The SVN ablation's two key arms, Mix + TD + BRAC on
# 2ant Expert with no normalization and with SVN, both with a trained mixer, run 4x longer than
# sweeps/small/svn_ablation.yaml: 40K updates (paper 500K), 2 x 128 networks (4 x 512), batches of
# 8 x 20 (32 x 20), 2 seeds (8), 3 evaluation episodes (10).
name: svn_long
fixed: {task: 2ant, dataset: expert, decomposition: mix, value_learning: td, extraction: brac, alpha: 1.0,
        hidden_dim: 128, hidden_layers: 2, batch_sequences: 8, sequence_length: 20, mixer_embed_dim: 32, hypernet_hidden_dim: 128,
        num_updates: 40000, log_every: 500, eval_every: 5000, eval_episodes: 3}
grid:
  normalization: [none, svn]
seeds: 2
