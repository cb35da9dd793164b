# Search space of `flexdis tune --algo ppo` (format: src/flexdisassembly/tuning/space.py).
# Ranges around the paper's Table 1 (learning rate 0.003, minibatch 64, gamma 0.99,
# GAE lambda 0.95), which every range contains: a study's first trial is that config.
# Learning rates on a log scale. Rollout = n_envs (8, flexdisassembly/data/agents/ppo.yaml) x n_steps;
# every choice of n_steps x 8 is a multiple of every batch_size choice.
params:
  learning_rate: {type: float, low: 1.0e-4, high: 1.0e-2, log: true}
  batch_size: {type: categorical, choices: [32, 64, 128, 256]}
  gamma: {type: float, low: 0.9, high: 0.999}
  gae_lambda: {type: float, low: 0.8, high: 0.99}
  n_steps: {type: categorical, choices: [64, 128, 256, 512]}
  n_epochs: {type: int, low: 3, high: 20}
  clip_range: {type: float, low: 0.1, high: 0.4}
  ent_coef: {type: float, low: 0.0, high: 0.01}
sampler: {n_startup_trials: 5}
# successive halving over the population (tuning/pruners.py), chosen by benchmarks/tune_pruning_saving.py (docs/tuning.md)
pruner: {type: successive_halving, reduction_factor: 2, n_warmup_evaluations: 2}
