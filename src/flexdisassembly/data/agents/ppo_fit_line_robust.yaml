# Robust residual PPO on the fit_line base (docs/generalisation.md, "Sim gap"): the policy
# corrects the scripted fit_line controller (least-squares direction fit over every reading,
# force-adaptive probe; features type line_fit) by at most 5 mm per axis, trained on a task
# whose sensor and element are randomised per episode inside the compiled JAX loop: white
# noise 0 to 2 N, a bias of sigma 0 to 1 N, a first-order lag 0 to 0.5, Coulomb friction 0 to
# 2 N, the robot's motion term -60 to -20 N/m, a tracking gain 0.98 to 1.0. One command:
#   flexdis train --config ppo_fit_line_robust --out RUN
# pretrained:robust is this config with a 2.5 mm residual, scaled down by 300 N/m / k on stiffer
# elements (without that its residuals miss the robot's k=1500,phi=10 by 0.004 to 0.007;
# docs/generalisation.md, "Seventh round"), heavier force shaping, half the steps:
#   flexdis train --config ppo_fit_line_robust --set 'features={type: line_fit, residual_scale: 0.05, residual_k_ref: 300}' \
#     --set force_shaping=20.0 --steps 500000 --out RUN
algo: ppo
scenario: k=10:1500,phi=-90:90
steps: 1000000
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
  net_arch: [128, 128]
  log_std_init: -1.5
  normalize_observations: true
  force_shaping: 10.0
  features:
    type: line_fit
    residual_scale: 0.1
task:
  force_noise_std: [0.0, 2.0]
  force_bias_std: [0.0, 1.0]
  force_lag: [0.0, 0.5]
  friction_force: [0.0, 2.0]
  force_motion_gain: [-60.0, -20.0]
  tracking_gain: [0.98, 1.0]
