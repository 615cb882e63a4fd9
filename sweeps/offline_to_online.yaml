# The paper's offline-to-online study (Fig. "Performance in offline-to-online MARL"): 500K offline
# updates, then 500K updates of pure online training on fresh rollouts (no offline data mixed in),
# evaluation every 50K over 10 episodes; BRAC against AWR with Mix and VDN. The paper's tasks are
# not named in its text: here the three MA-MuJoCo tasks on the Medium tiers marl-recipe builds
# (online training needs the dataset's own environment, and OMIGA's observations, 113 wide on
# 2ant, match no gymnasium-robotics v5 environment, whose are 63).
name: offline_to_online
fixed: {paper_scale: true, mode: offline_to_online, value_learning: td, alpha: 1.0, num_updates: 500000, online_updates: 500000,
        eval_every: 50000, eval_episodes: 10, log_every: 5000}
grid:
  decomposition: [mix, vdn]
  extraction: [brac, awr]
zip:
  - - {task: 2ant, dataset: medium}
    - {task: 3hopper, dataset: medium}
    - {task: 6halfcheetah, dataset: medium}
seeds: 4
