# The didactic study with adaptive seeds: 2 seeds per configuration (TD, SARSA), more (up to 5)
# only while VDN vs Mix is unresolved. TD (Mix 8, VDN 7 in every seed) stops at 2 as resolved;
# SARSA (7 and 7) stops at 2 as a tie.
name: didactic_adaptive
fixed: {task: two_step_game, dataset: uniform, extraction: brac}
grid:
  decomposition: [vdn, mix]
  value_learning: [td, sarsa]
seeds: {min: 2, max: 5, until_resolved: {axis: decomposition, within: [value_learning]}}
