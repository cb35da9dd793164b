# PPO tuned on OO by `flexdis tune` (study 'ppo-OO', 16 trials of 30,000 steps; commands and the
# comparison with Table 1 on the same budget: docs/tuning.md). Not a replacement for ppo.yaml (the paper's config).
# Best of 15 completed trials: trial 6, score 0.7294 = mean reward 0.5694 + success 0.1600
# on 50 validation episodes of OO after 30,000 training steps (seed 6). Use: flexdis train --algo ppo --config THIS_FILE ...
# or flexdis reproduce ... --config ppo=THIS_FILE. Tuned keys: batch_size, clip_range, ent_coef, gae_lambda, gamma, learning_rate, n_epochs, n_steps.
learning_rate: 0.0018796082554410785
# tuned at a constant rate (ppo.yaml's linear decay came later)
learning_rate_schedule: constant
batch_size: 128
gamma: 0.9236186248347786
gae_lambda: 0.9206469425235477
n_envs: 8
n_steps: 128
n_epochs: 4
clip_range: 0.34899833710869527
ent_coef: 0.006973925984165411
vf_coef: 0.5
max_grad_norm: 0.5
net_arch:
- 64
- 64
normalize_observations: true
