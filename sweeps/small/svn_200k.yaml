# Does the actor-side remedy alone amplify slowly where SVN does not? (issue 28, item 1) The paper
# contrasts the remedy alone with SVN plus the remedy over 500K updates of 4 x 512 networks; the
# 40K-update study (mixer_stability_2ant.yaml) stopped at 257 against 276. Here the same arms on
# 2ant Expert (version-2 tier), Mix + TD + BRAC under Adam, 5x longer: 200K updates (40% of the
# paper's horizon), 2 x 128 networks, batches of 8 x 20, 3 seeds, evaluated every 20K updates
# (3 episodes), checkpointed every 10K so a stopped machine loses at most 10K updates of a pack.
# svn_only (SVN without the remedy) diverged by 38K updates at 40K; it stops early here too.
name: svn_200k
fixed: {mode: offline, task: 2ant, dataset: expert, decomposition: mix, value_learning: td, extraction: brac, alpha: 1.0,
        critic_optimizer: adam, hidden_dim: 128, hidden_layers: 2, batch_sequences: 8, sequence_length: 20,
        mixer_embed_dim: 32, hypernet_hidden_dim: 128, num_updates: 200000, log_every: 1000, eval_every: 20000,
        eval_episodes: 3, checkpoint_interval: 10000}
grid:
  normalization: [actor, svn, svn_only]
seeds: 3
pack: 3  # an arm's three seeds share one graph
