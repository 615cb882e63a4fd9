# The paper's didactic study: VDN vs Mix on the two-step game, 5 seeds (TD; SARSA as the contrast).
name: didactic
fixed: {task: two_step_game, dataset: uniform, extraction: brac}
grid:
  decomposition: [vdn, mix]
  value_learning: [td, sarsa]
seeds: 5
