# The paper's discrete control (Fig. "Performance comparison on discrete control"): the four
# decompositions on SMACv1 3m and 2s3z (Good and Medium) and SMACv2 terran_5_vs_5 and zerg_5_vs_5
# (Replay), 1M updates, evaluation every 50K over 10 episodes. Real SMAC needs the StarCraft II
# binary, so these are the SMAX maps of the same names with the datasets marl-recipe builds
# (`recipe data build 3m good`; `pip install -e '.[smax]'`). The paper does not say which value
# learning and extraction its bars use: TD with AWR is our choice (AWR is its stable extraction).
name: discrete
fixed: {paper_scale: true, mode: offline, value_learning: td, extraction: awr, alpha: 1.0, num_updates: 1000000, eval_every: 50000,
        eval_episodes: 10, log_every: 5000}
grid:
  decomposition: [cen, mix, vdn, dec]
zip:
  - - {task: 3m, dataset: good}
    - {task: 3m, dataset: medium}
    - {task: 2s3z, dataset: good}
    - {task: 2s3z, dataset: medium}
    - {task: terran_5_vs_5, dataset: replay}
    - {task: zerg_5_vs_5, dataset: replay}
seeds: 8
