# Is SVN doing the work? (issue 16) The same arms as mixer_stability_6halfcheetah.yaml on 2ant
# Expert with sweeps/small/svn_long.yaml's settings: 40K updates, 2 x 128 networks, batches of 8 x 20,
# 3 evaluation episodes. 2 agents: where the README first credited SVN with Mix's stability.
name: mixer_stability_2ant
fixed: {mode: offline, task: 2ant, dataset: expert, value_learning: td, extraction: brac, alpha: 1.0,
        hidden_dim: 128, hidden_layers: 2, batch_sequences: 8, sequence_length: 20, mixer_embed_dim: 32, hypernet_hidden_dim: 128,
        num_updates: 40000, log_every: 500, eval_every: 5000, eval_episodes: 3}
zip:  # every entry names the same keys (a spec rule)
  - - {decomposition: cen, normalization: actor, critic_optimizer: adam, mixer_stabilizer: none}
    - {decomposition: vdn, normalization: actor, critic_optimizer: adam, mixer_stabilizer: none}
    - {decomposition: mix, normalization: none, critic_optimizer: adam, mixer_stabilizer: none}
    - {decomposition: mix, normalization: actor, critic_optimizer: adam, mixer_stabilizer: none}
    - {decomposition: mix, normalization: svn_only, critic_optimizer: adam, mixer_stabilizer: none}
    - {decomposition: mix, normalization: svn, critic_optimizer: adam, mixer_stabilizer: none}
    - {decomposition: mix, normalization: none, critic_optimizer: sgd, mixer_stabilizer: none}
    - {decomposition: mix, normalization: actor, critic_optimizer: sgd, mixer_stabilizer: none}
    - {decomposition: mix, normalization: svn_only, critic_optimizer: sgd, mixer_stabilizer: none}
    - {decomposition: mix, normalization: svn, critic_optimizer: sgd, mixer_stabilizer: none}
    - {decomposition: mix, normalization: svn, critic_optimizer: adam, mixer_stabilizer: state_norm}
    - {decomposition: mix, normalization: svn, critic_optimizer: adam, mixer_stabilizer: convex}
    - {decomposition: mix, normalization: svn, critic_optimizer: adam, mixer_stabilizer: gain_penalty}
seeds: 3
pack: 3  # the Adam arms' three seeds share one graph (SGD arms train alone)
