algo: ppo
scenario: OO
steps: 300000
seed: 0
backend: jax
hyperparameters:
  learning_rate: 0.003
  learning_rate_schedule: linear
  batch_size: 64
  gamma: 0.99
  gae_lambda: 0.95
  n_envs: 8
  n_steps: 256
  n_epochs: 10
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  net_arch:
  - 64
  - 64
  normalize_observations: true
task: {}
