"""The evaluation cache's identity rules: a cached result is the result of THIS policy file
under THESE settings, or it is not used.

* The key hashes the policy file's content (SHA-256 of ``policy.npz``) with every
  evaluation setting (test scenario text, episodes, first seed, simulator, the full task
  config) and :data:`CACHE_VERSION`; a retrained, replaced or corrupted policy gets
  another key, a missing one an error before any cache is read.
* The entry repeats the policy digest and the settings; :func:`read_entry` uses it only
  if they all match (a hand-copied or stale file is recomputed, not trusted).
* NaN metrics (``steps_to_extraction`` of an agent that never extracts) are written as
  JSON null and read back as NaN, so a cached result equals a fresh one.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from flexdisassembly.agents.run_folder import POLICY_FILE

CACHE_VERSION = 2


def policy_digest(run_dir: str | Path) -> str:
    """SHA-256 of the run's policy file (FileNotFoundError naming it if absent)."""
    path = Path(run_dir) / POLICY_FILE
    if not path.is_file():
        raise FileNotFoundError(f"policy: {str(path)!r} does not exist (is the run finished?)")
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def settings(test_text: str, episodes: int, seed: int, env: str, task: dict[str, Any], digest: str) -> dict[str, Any]:
    return {"version": CACHE_VERSION, "policy_sha256": digest, "test": test_text, "episodes": int(episodes),
            "seed": int(seed), "env": env, "task": task}


def key(s: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(s, sort_keys=True).encode()).hexdigest()[:20]


def restore_nan(x: Any) -> Any:
    """JSON null (how NaN metrics are written) back to NaN."""
    if x is None:
        return float("nan")
    if isinstance(x, dict):
        return {k: restore_nan(v) for k, v in x.items()}
    if isinstance(x, list):
        return [restore_nan(v) for v in x]
    return x


def read_entry(path: Path, s: dict[str, Any]) -> dict[str, Any] | None:
    """The cached metrics if ``path`` is a valid entry for exactly these settings."""
    try:
        entry = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(entry, dict) or entry.get("settings") != json.loads(json.dumps(s)):
        return None
    metrics = entry.get("metrics")
    return restore_nan(metrics) if isinstance(metrics, dict) else None
