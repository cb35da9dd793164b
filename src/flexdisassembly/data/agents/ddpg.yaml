# Deep Deterministic Policy Gradient. The first five keys are Table 1 of Tapia Sal Paz
# et al. (2025). The rest are our choices (docs/agents.md): Gaussian exploration noise
# (sigma 0.1 of the action range), small networks, 8 parallel envs per seed with one
# gradient step per vector step.
learning_rate: 0.001
buffer_size: 1000000
batch_size: 256
tau: 0.005
gamma: 0.99
learning_starts: 1000
n_envs: 8
train_freq: 1
gradient_steps: 1
action_noise_std: 0.1
net_arch: [64, 64]
normalize_observations: true
