# PPO with memory (docs/generalisation.md): the paper's PPO (ppo.yaml) seeing the local_estimate
# features: the last moves and force readings in a frame turned by an online estimate of the
# extraction direction, so an element at any admitted direction and stiffness looks like the
# one trained on. Use: flexdis train --config ppo_memory --backend jax --scenario OO --out RUN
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
# std 0.37 at the start instead of 1: with a std of 1 most sampled moves are clipped to the
# box and the learned direction stays imprecise (measured: docs/generalisation.md)
log_std_init: -1.0
normalize_observations: true
features:
  type: local_estimate
  history: 8
