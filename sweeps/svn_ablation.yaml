# The paper's analysis (Sec. "Divergent dynamics"): on 2ant Expert, Mix with TD and no normalization,
# the actor-side remedy and SVN, beside VDN and decentralized critics. The paper: 8 seeds, 500K updates.
name: svn_ablation
fixed: {paper_scale: true, task: 2ant, dataset: omiga/mamujoco/2ant/Expert, value_learning: td, extraction: brac, num_updates: 500000,
        eval_every: 50000, log_every: 1000}
zip:
  - - {decomposition: mix, normalization: none}
    - {decomposition: mix, normalization: actor}
    - {decomposition: mix, normalization: svn}
    - {decomposition: vdn, normalization: actor}
    - {decomposition: dec, normalization: actor}
seeds: 8
