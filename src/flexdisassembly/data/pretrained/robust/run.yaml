algo: ppo
scenario: k=10:1500,phi=-90:90
steps: 500000
seed: 0
backend: jax
hyperparameters:
  learning_rate: 0.0003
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
  log_std_init: -1.5
  force_shaping: 20.0
  features:
    type: line_fit
    residual_scale: 0.05
    residual_k_ref: 300
task:
  force_noise_std:
  - 0.0
  - 2.0
  force_bias_std:
  - 0.0
  - 1.0
  force_lag:
  - 0.0
  - 0.5
  friction_force:
  - 0.0
  - 2.0
  tracking_gain:
  - 0.98
  - 1.0
  force_motion_gain:
  - -60.0
  - -20.0
