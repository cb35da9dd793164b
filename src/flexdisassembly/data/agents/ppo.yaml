# Proximal Policy Optimization. learning_rate, batch_size, gamma and gae_lambda are
# Table 1 of Tapia Sal Paz et al. (2025) (batch_size = minibatch size). The rest are
# Stable-Baselines3 defaults except n_envs / n_steps (8 envs x 256 steps = the default
# 2048-step rollout) and the learning rate, which decays linearly from Table 1's 0.003
# to 0: at a constant 0.003 most seeds collapse late in training (docs/agents.md).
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
net_arch: [64, 64]
normalize_observations: true
