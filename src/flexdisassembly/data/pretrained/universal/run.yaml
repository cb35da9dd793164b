algo: ppo
scenario: k=10:1500,phi=-90:90
steps: 2000000
seed: 0
backend: jax
hyperparameters:
  learning_rate: 0.001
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
  - 128
  - 128
  normalize_observations: true
  log_std_init: -1.0
  force_shaping: 10
  force_noise_rel:
  - 0.0
  - 0.02
  features:
    type: local_residual
    history: 8
    residual_scale: 0.1
task: {}
