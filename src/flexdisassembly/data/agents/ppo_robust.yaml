# Robust residual PPO (docs/generalisation.md, "Sim gap"): ppo_residual trained on a task whose
# sensor and force law are randomised per episode (domain randomisation, Tobin et al. 2017):
# each episode draws its white-noise level (0 to 2 N), a bias (sigma 0 to 1 N, constant in the
# episode), a first-order sensor lag (0 to 0.5) and a Coulomb friction (0 to 2 N), uniformly in
# these ranges, inside the compiled JAX loop. A whole run config (algorithm, scenario, steps,
# task), so one command repeats it:
#   flexdis train --config ppo_robust --out RUN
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
  net_arch: [128, 128]
  log_std_init: -1.0
  normalize_observations: true
  force_shaping: 10.0
  force_noise_rel: [0.0, 0.02]
  features:
    type: local_residual
    history: 8
    residual_scale: 0.1
task:
  force_noise_std: [0.0, 2.0]
  force_bias_std: [0.0, 1.0]
  force_lag: [0.0, 0.5]
  friction_force: [0.0, 2.0]
