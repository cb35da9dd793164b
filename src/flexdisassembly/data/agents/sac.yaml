# Soft Actor-Critic. The first five keys are Table 1 of Tapia Sal Paz et al. (2025),
# found there with Optuna. The paper is silent on the rest; our choices, measured in
# docs/agents.md: small networks (the observation is 5-D) and 8 parallel envs per seed
# with one gradient step per vector step, which makes 300,000-step runs affordable.
learning_rate: 0.003
buffer_size: 1000000
batch_size: 256
tau: 0.005
gamma: 0.99
learning_starts: 1000
n_envs: 8
train_freq: 1
gradient_steps: 1
ent_coef: auto
net_arch: [64, 64]
normalize_observations: true
