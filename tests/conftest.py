"""Shared test fixtures."""

import os
import tempfile

import numpy as np
import pytest

# Checkpoint signatures (flexdisassembly.signing) use a throw-away key, not the user's.
os.environ.setdefault("FLEXDIS_SIGNING_KEY", os.path.join(tempfile.mkdtemp(prefix="flexdis-key-"), "signing.key"))


class RandomPolicy:
    """Uniform random actions in the batched-policy interface of ``flexdisassembly.evaluation``."""

    def __init__(self, seed=0):
        self.rng = np.random.default_rng(seed)

    def reset(self, n):
        pass

    def __call__(self, obs, info):
        return self.rng.uniform(-1, 1, (obs.shape[0], 3)).astype(np.float32)


@pytest.fixture
def random_policy():
    """The floor a trained agent must beat on a tiny budget."""
    return RandomPolicy(seed=0)


def pytest_configure(config):
    """Keep the suite hermetic: JAX's persistent compilation cache (and any other
    per-user cache of the package) goes to a folder of this test session, not to
    the user's ~/.cache. Subprocesses started by tests inherit it."""
    import os
    import tempfile

    if "FLEXDIS_CACHE_DIR" not in os.environ:
        os.environ["FLEXDIS_CACHE_DIR"] = tempfile.mkdtemp(prefix="flexdis-test-cache-")
