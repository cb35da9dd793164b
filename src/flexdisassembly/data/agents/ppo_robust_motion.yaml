# Robust residual PPO on the robot's identified sensor (docs/generalisation.md, "Sim gap"):
# ppo_residual trained on a task whose sensor is randomised per episode around what the
# simulated iiwa does (data/robot/identification.json, docs/robot.md): a sensed offset of
# -20 to -60 N per m of the step's move (the robot's -8.0 N per m/s of TCP speed at its 0.2 s
# control period is -40 N/m), white noise 0 to 2 N (the robot's 0.95 N inside), a bias of
# sigma 0 to 1 N, a first-order lag 0 to 0.1 (the robot's 0.06) and a tracking gain 0.98 to
# 1.0 (the robot's 0.995); inside the compiled JAX loop. One command repeats it:
#   flexdis train --config ppo_robust_motion --out RUN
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
  force_lag: [0.0, 0.1]
  force_motion_gain: [-60.0, -20.0]
  tracking_gain: [0.98, 1.0]
