# Residual PPO (docs/generalisation.md): the policy corrects a scripted base instead of acting
# alone. The base (baseline estimate_line) probes three times 1.5 cm from G, estimates the
# extraction direction from the force readings (the local_estimate features' estimate) and pulls
# along the estimated line, back onto it in every step; the policy's action is added to it
# (residual_scale 0.1 of a step: 5 mm at most per axis; 0.25 and 0.5 measured worse, see
# docs/generalisation.md), seeing the local_estimate features plus its offset from the line.
# Trained with the force shaping term and a per-episode sensor noise level drawn from [0, 2 %],
# so it is as good on a clean sensor as on a noisy one (JAX backend: both are training-only options).
# Use: flexdis train --config ppo_residual --backend jax --scenario "k=10:1500,phi=-90:90" --out RUN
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
