# Search space of `flexdis tune --algo sac` (format: src/flexdisassembly/tuning/space.py).
# Ranges around the paper's Table 1 (learning rate 0.003, buffer 1e6, batch 256,
# tau 0.005, gamma 0.99), which every range contains: a study's first trial is that
# config. Learning rate and tau on a log scale.
params:
  learning_rate: {type: float, low: 1.0e-4, high: 1.0e-2, log: true}
  buffer_size: {type: categorical, choices: [10000, 100000, 1000000]}
  batch_size: {type: categorical, choices: [64, 128, 256, 512]}
  tau: {type: float, low: 1.0e-3, high: 5.0e-2, log: true}
  gamma: {type: float, low: 0.9, high: 0.999}
  learning_starts: {type: categorical, choices: [200, 1000, 5000]}
sampler: {n_startup_trials: 5}
# successive halving over the population (tuning/pruners.py), chosen by benchmarks/tune_pruning_saving.py (docs/tuning.md)
pruner: {type: successive_halving, reduction_factor: 2, n_warmup_evaluations: 2}
