# Does Mix catch up with more updates? (issue 8) In sweeps/small/design_space.yaml (1,000 updates)
# Mix + BRAC collapses on 6halfcheetah (normalized -0.55 with TD) where cen and VDN reach 0.65-0.71.
# The same cell with 5x the updates: 6halfcheetah Medium, TD + BRAC, cen / mix / vdn at the
# recipe's normalization (mix: SVN; cen, vdn: the actor-side remedy), and Mix without normalization,
# with the actor remedy only, with a frozen mixer, with AWR instead of BRAC, and with the paper's
# batch of 32 x 20; 2 x 64 networks, batches of 8 x 10 (else), 5,000 updates, 2 seeds.
name: mix_longer
fixed: {mode: offline, task: 6halfcheetah, dataset: medium, value_learning: td, extraction: brac, alpha: 1.0,
        hidden_dim: 64, hidden_layers: 2, batch_sequences: 8, sequence_length: 10, num_updates: 5000,
        log_every: 250, eval_every: 1000, eval_episodes: 3, mixer_embed_dim: 16, hypernet_hidden_dim: 64}
zip:  # every entry names the same keys (a spec rule): the others' values are the fixed ones and the recipe's normalization
  - - {decomposition: cen, normalization: actor, freeze_mixer: false, extraction: brac, batch_sequences: 8, sequence_length: 10}
    - {decomposition: vdn, normalization: actor, freeze_mixer: false, extraction: brac, batch_sequences: 8, sequence_length: 10}
    - {decomposition: mix, normalization: svn, freeze_mixer: false, extraction: brac, batch_sequences: 8, sequence_length: 10}
    - {decomposition: mix, normalization: none, freeze_mixer: false, extraction: brac, batch_sequences: 8, sequence_length: 10}
    - {decomposition: mix, normalization: actor, freeze_mixer: false, extraction: brac, batch_sequences: 8, sequence_length: 10}
    - {decomposition: mix, normalization: svn, freeze_mixer: true, extraction: brac, batch_sequences: 8, sequence_length: 10}
    - {decomposition: mix, normalization: svn, freeze_mixer: false, extraction: awr, batch_sequences: 8, sequence_length: 10}
    - {decomposition: mix, normalization: svn, freeze_mixer: false, extraction: brac, batch_sequences: 32, sequence_length: 20}
seeds: 2
