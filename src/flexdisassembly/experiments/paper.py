"""The seed paper's published numbers (Table 2), to compare against (docs/task.md)."""

from __future__ import annotations

#: (algo, train, test) -> (mean reward, success rate), Tapia Sal Paz et al. 2025, Table 2.
TABLE2 = {
    ("sac", "SS", "SS"): (0.85, 1.00),
    ("sac", "OO", "SS"): (0.60, 1.00),
    ("sac", "OO", "OO"): (0.61, 1.00),
    ("sac", "OO", "UO"): (0.48, 0.00),
    ("sac", "OO", "OU"): (-0.08, 0.00),
    ("sac", "OO", "UU"): (-0.05, 0.00),
    ("ddpg", "SS", "SS"): (0.75, 1.00),
    ("ddpg", "OO", "SS"): (0.44, 1.00),
    ("ddpg", "OO", "OO"): (0.44, 1.00),
    ("ddpg", "OO", "UO"): (0.48, 0.57),
    ("ddpg", "OO", "OU"): (-0.25, 0.00),
    ("ddpg", "OO", "UU"): (-0.02, 0.00),
    ("ppo", "SS", "SS"): (0.80, 1.00),
    ("ppo", "OO", "SS"): (0.62, 1.00),
    ("ppo", "OO", "OO"): (0.62, 1.00),
    ("ppo", "OO", "UO"): (0.62, 1.00),
    ("ppo", "OO", "OU"): (-0.46, 0.00),
    ("ppo", "OO", "UU"): (-0.47, 0.00),
}

#: The paper's protocol (section 4.2.1).
SEEDS = 50
STEPS = 300_000
TEST_EPISODES = 100
