# The paper's value-scale analysis at a scale 2 CPU cores finish (issue 8): 2ant on the Expert tier
# marl-recipe builds; Mix with TD and BRAC without normalization, with the actor-side remedy and
# with SVN, beside VDN and dec; and the open question of the paper's public code, whose mixer is
# never trained: Mix with its mixer frozen at initialization, without normalization and with SVN.
# Reduced from the paper: 2 x 128 networks (4 x 512), batches of 8 x 20 (32 x 20), 10K updates
# (500K), 3 seeds (8), 3 evaluation episodes (10).
name: svn_ablation
fixed: {task: 2ant, dataset: expert, value_learning: td, extraction: brac, alpha: 1.0, hidden_dim: 128, hidden_layers: 2,
        batch_sequences: 8, sequence_length: 20, mixer_embed_dim: 32, hypernet_hidden_dim: 128, num_updates: 10000, log_every: 250,
        eval_every: 2500, eval_episodes: 3}
zip:  # every entry names the same keys (a spec rule)
  - - {decomposition: mix, normalization: none, freeze_mixer: false}
    - {decomposition: mix, normalization: actor, freeze_mixer: false}
    - {decomposition: mix, normalization: svn, freeze_mixer: false}
    - {decomposition: vdn, normalization: actor, freeze_mixer: false}
    - {decomposition: dec, normalization: actor, freeze_mixer: false}
    - {decomposition: mix, normalization: none, freeze_mixer: true}
    - {decomposition: mix, normalization: svn, freeze_mixer: true}
seeds: 3
