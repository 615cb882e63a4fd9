# The paper's "Compatibility of Mix" figure (issue 17): two published offline MARL algorithms with
# their own decomposition and with Mix, on SMACv1 3m and 2s3z, Good and Medium (the paper's tasks;
# its figure's .tex has no data or settings). Here the SMAX stand-ins of those maps with
# marl-recipe's built tiers (`pip install -e '.[smax]'`): the real SMAC needs the StarCraft II binary.
# Each algorithm at its authors' defaults (sources in the option files):
# - OMIGA (recipe/value/omiga.py, recipe/extract/omiga.py): alpha 10, lr 5e-4, 2 x 256 networks,
#   mixer hidden 64, batches of 128 transitions, one critic head without LayerNorm, each network's
#   gradient clipped to norm 1 (omiga_grad_clip, the default); its own decomposition: lin (linear,
#   state-weighted).
# - MAC-Flow (recipe/extract/macflow.py): its discrete agent's lr 3e-4, 4 x 256 networks, two critic
#   heads with LayerNorm, distillation weight alpha 3, 10 flow steps, batches of 32 x 20, the
#   critic seeing the one-step actor's argmax (macflow_discrete_q, the default: Q reaches neither
#   the actor nor, through it, the decomposition); its own decomposition: vdn, with TD to the
#   one-step actor's next action.
# Mix runs at the recipe's normalization (SVN), the others at the actor remedy (which neither
# algorithm's loss reads). 1M updates, 5 seeds.
name: compatibility
fixed: {paper_scale: true, mode: offline, num_updates: 1000000, eval_every: 50000, eval_episodes: 10, omiga_alpha: 10.0, flow_steps: 10}
zip:  # every entry names the same keys (a spec rule)
  - - {decomposition: lin, value_learning: omiga, extraction: omiga, alpha: 1.0, lr: 5.0e-4, hidden_dim: 256, hidden_layers: 2,
       hypernet_hidden_dim: 64, critic_heads: 1, critic_layernorm: false, batch_sequences: 128, sequence_length: 1}
    - {decomposition: mix, value_learning: omiga, extraction: omiga, alpha: 1.0, lr: 5.0e-4, hidden_dim: 256, hidden_layers: 2,
       hypernet_hidden_dim: 64, critic_heads: 1, critic_layernorm: false, batch_sequences: 128, sequence_length: 1}
    - {decomposition: vdn, value_learning: td, extraction: macflow, alpha: 3.0, lr: 3.0e-4, hidden_dim: 256, hidden_layers: 4,
       hypernet_hidden_dim: 128, critic_heads: 2, critic_layernorm: true, batch_sequences: 32, sequence_length: 20}
    - {decomposition: mix, value_learning: td, extraction: macflow, alpha: 3.0, lr: 3.0e-4, hidden_dim: 256, hidden_layers: 4,
       hypernet_hidden_dim: 128, critic_heads: 2, critic_layernorm: true, batch_sequences: 32, sequence_length: 20}
  - - {task: 3m, dataset: good}
    - {task: 3m, dataset: medium}
    - {task: 2s3z, dataset: good}
    - {task: 2s3z, dataset: medium}
seeds: 5
