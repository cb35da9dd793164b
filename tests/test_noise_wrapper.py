"""RelativeForceNoise: the policy reads F (1 + rel n); the stream restarts at reset."""

import numpy as np
import pytest

from flexdisassembly.evaluation.noise import RelativeForceNoise


class Echo:
    """A policy whose action is the force it read (so the test sees what it saw)."""

    def reset(self, n):
        self.n = n

    def __call__(self, obs, info=None):
        return np.repeat(obs[:, 3:4], 3, axis=1)


def test_reads_proportional_noise_and_repeats_after_reset():
    obs = np.tile(np.array([[0.1, 0.0, 0.0, 50.0, 0.1]], dtype=np.float32), (4000, 1))
    w = RelativeForceNoise(Echo(), 0.02, seed=3)
    w.reset(4000)
    seen = w(obs, {})[:, 0]
    assert np.std(seen / 50.0 - 1.0) == pytest.approx(0.02, rel=0.05)
    assert obs[0, 3] == 50.0  # the caller's observation is not modified
    w.reset(4000)
    assert np.array_equal(w(obs, {})[:, 0], seen)
    zero = RelativeForceNoise(Echo(), 0.0)
    zero.reset(4000)
    assert np.array_equal(zero(obs, {})[:, 0], obs[:, 3])


@pytest.mark.parametrize("rel", [-0.1, 1.5, "0.02", True, [0.0, 0.02]])
def test_bad_rel_is_refused(rel):
    with pytest.raises(ValueError, match=r"rel: must be (a|one) number in \[0, 1\]"):
        RelativeForceNoise(Echo(), rel)


def test_one_formula_for_training_and_evaluation_noise():
    """The evaluation wrapper and the JAX training env read the same formula and range."""
    from flexdisassembly.observation import relative_noise as noise

    f, n = np.array([0.0, 2.0, 5.0]), np.array([0.3, -0.5, -40.0])
    assert np.array_equal(noise.sensed_force(f, 0.1, n), np.maximum(f * (1 + 0.1 * n), 0.0))
    assert noise.noise_range(1.0) == (1.0, 1.0)  # one range: [0, 1] for both
    w = RelativeForceNoise(Echo(), 1.0)
    assert w.rel == 1.0
