# The paper's main figure (Fig. "Best performance according to design choices"): 16,384 runs.
# 4 decompositions x 2 extractions x 4 alphas x 4 tasks x 4 datasets x 8 seeds = 4,096 for each of
# TD and SARSA; IQL the same x 2 expectiles = 8,192. Datasets: OG-MARL's OMIGA MaMuJoCo tiers and
# OMAR's simple_spread tiers (`recipe data download omiga/mamujoco/2ant` etc.; planning needs no data).
# Each run trains, evaluates and is scored in the layout its data was recorded in (layout: auto):
# omiga for MA-MuJoCo, omar for simple_spread (README "Layouts"). `recipe data check NAME` first.
# The paper does not list its alpha and expectile values: these are ours.
name: figure_main
fixed:
  paper_scale: true  # the paper's sizes: 4 x 512 networks, batches of 32 x 20, mixer 32 / hypernetworks 128
  mode: offline
  num_updates: 500000
  eval_every: 50000
  eval_episodes: 10
  log_every: 5000
  # Compiled once per run (~20 s on a 2-core CPU, against hours of updates): 1.25x a paper-size
  # eager update there; falls back to eager where compilation fails (recipe bench measures both).
  compile: true
grid:
  decomposition: [cen, mix, vdn, dec]
  value_learning: [td, sarsa, iql]
  extraction: [brac, awr]
  alpha: [0.1, 0.3, 1.0, 3.0]
conditional:
  - when: {value_learning: iql}
    grid: {expectile: [0.7, 0.9]}
zip:
  - - {task: 2ant, dataset: omiga/mamujoco/2ant/Expert}
    - {task: 2ant, dataset: omiga/mamujoco/2ant/Medium}
    - {task: 2ant, dataset: omiga/mamujoco/2ant/Medium-Expert}
    - {task: 2ant, dataset: omiga/mamujoco/2ant/Medium-Replay}
    - {task: 3hopper, dataset: omiga/mamujoco/3hopper/Expert}
    - {task: 3hopper, dataset: omiga/mamujoco/3hopper/Medium}
    - {task: 3hopper, dataset: omiga/mamujoco/3hopper/Medium-Expert}
    - {task: 3hopper, dataset: omiga/mamujoco/3hopper/Medium-Replay}
    - {task: 6halfcheetah, dataset: omiga/mamujoco/6halfcheetah/Expert}
    - {task: 6halfcheetah, dataset: omiga/mamujoco/6halfcheetah/Medium}
    - {task: 6halfcheetah, dataset: omiga/mamujoco/6halfcheetah/Medium-Expert}
    - {task: 6halfcheetah, dataset: omiga/mamujoco/6halfcheetah/Medium-Replay}
    - {task: simple_spread, dataset: omar/mpe/simple_spread/Expert}
    - {task: simple_spread, dataset: omar/mpe/simple_spread/Medium}
    - {task: simple_spread, dataset: omar/mpe/simple_spread/Medium-Replay}
    - {task: simple_spread, dataset: omar/mpe/simple_spread/Random}
seeds: 8
resources: {cpus: 1, gpus: 0}
