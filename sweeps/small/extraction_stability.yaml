# Extraction stability at 10% of the horizon (issue 40, item 2): does BRAC degrade over long
# training where AWR holds? 6halfcheetah and 2ant medium (version 2), Mix and VDN x BRAC and AWR,
# TD, each at the alpha design_space_10x chose for that cell (seeds 0-2, in-sample), 5 seeds,
# 50,000 updates (10% of the paper's 500K), evaluated every 2,500 over 10 episodes (the paper's),
# checkpointed every 5,000 by default. 40 runs, 2M run-updates, packed by cell (5 seeds each).
# The statistic, fixed before the run: analysis/claims/extraction_stability.py (per run the drop
# from its best evaluation to its last; BRAC's mean drop minus AWR's, per task and decomposition).
name: extraction_stability
fixed: {mode: offline, dataset: medium, value_learning: td, hidden_dim: 64, hidden_layers: 2, batch_sequences: 8,
        sequence_length: 10, num_updates: 50000, log_every: 500, eval_every: 2500, eval_episodes: 10,
        mixer_embed_dim: 16, hypernet_hidden_dim: 64}
zip:
  - - {task: 6halfcheetah, decomposition: mix, extraction: brac, alpha: 1.0}
    - {task: 6halfcheetah, decomposition: mix, extraction: awr, alpha: 1.0}
    - {task: 6halfcheetah, decomposition: vdn, extraction: brac, alpha: 0.3}
    - {task: 6halfcheetah, decomposition: vdn, extraction: awr, alpha: 1.0}
    - {task: 2ant, decomposition: mix, extraction: brac, alpha: 1.0}
    - {task: 2ant, decomposition: mix, extraction: awr, alpha: 0.3}
    - {task: 2ant, decomposition: vdn, extraction: brac, alpha: 1.0}
    - {task: 2ant, decomposition: vdn, extraction: awr, alpha: 0.3}
seeds: 5
