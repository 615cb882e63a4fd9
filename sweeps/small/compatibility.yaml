# sweeps/compatibility.yaml at a scale 2 CPU cores finish (issue 17): OMIGA with its linear
# decomposition (lin) and with Mix, MAC-Flow with its VDN and with Mix, on the SMAX stand-ins of 3m
# and 2s3z, Good and Medium, from the tiers marl-recipe builds (`pip install -e '.[smax]'`).
# Reduced from the authors' defaults alike for both: 2 x 64 networks (2 x 256 / 4 x 256), batches
# of 8 x 10, 3,000 updates (1M), 3 seeds, 3 evaluation episodes; their other settings as in
# sweeps/compatibility.yaml. Each option's setting reads only under its own option, so the grid below
# plans 2 x 48 runs, not 4 x 48.
name: compatibility_small
fixed: {mode: offline, hidden_dim: 64, hidden_layers: 2, mixer_embed_dim: 16, batch_sequences: 8, sequence_length: 10,
        num_updates: 3000, log_every: 250, eval_every: 1000, eval_episodes: 3, omiga_alpha: 10.0, flow_steps: 10}
zip:  # every entry names the same keys (a spec rule)
  - - {decomposition: lin, value_learning: omiga, extraction: omiga, alpha: 1.0, lr: 5.0e-4, hypernet_hidden_dim: 64,
       critic_heads: 1, critic_layernorm: false}
    - {decomposition: mix, value_learning: omiga, extraction: omiga, alpha: 1.0, lr: 5.0e-4, hypernet_hidden_dim: 64,
       critic_heads: 1, critic_layernorm: false}
    - {decomposition: vdn, value_learning: td, extraction: macflow, alpha: 3.0, lr: 3.0e-4, hypernet_hidden_dim: 64,
       critic_heads: 2, critic_layernorm: true}
    - {decomposition: mix, value_learning: td, extraction: macflow, alpha: 3.0, lr: 3.0e-4, hypernet_hidden_dim: 64,
       critic_heads: 2, critic_layernorm: true}
  - - {task: 3m, dataset: good}
    - {task: 3m, dataset: medium}
    - {task: 2s3z, dataset: good}
    - {task: 2s3z, dataset: medium}
grid:  # issue 28: the authors' settings (the defaults) beside what the first 48 runs trained with
  omiga_grad_clip: [0.0, 1.0]  # OMIGA's per-network gradient clip: 0 = none (the first runs), 1 = the authors'
  macflow_discrete_q: [softmax, argmax]  # the critic sees the softmax (the first runs) or the authors' argmax
seeds: 3
