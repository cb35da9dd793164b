"""The evaluation cache's identity rules: a cached result is the result of THIS policy file
under THESE settings, or it is not used.

* The key hashes the policy file's content (SHA-256 of ``policy.npz``) with every
  evaluation setting (test scenario text, episodes, first seed, simulator ``sim``, the
  full task config) and :data:`CACHE_VERSION`; a retrained, replaced or corrupted policy
  gets another key, a missing one an error before any cache is read.
* The entry repeats the policy digest and the settings, and carries an HMAC of settings
  and metrics under this user's signing key (:func:`flexdisassembly.signing.mac`);
  :func:`read_entry` uses it only if the settings match and the HMAC verifies (a
  hand-copied, hand-edited, stale or another user's file is recomputed, not trusted).
* The cache is an optimisation: a run folder that cannot be written (read-only, full)
  is still evaluated; :func:`write_entry` then skips the entry and says so in one line.
* NaN metrics (``steps_to_extraction`` of an agent that never extracts) are written as
  JSON null and read back as NaN, so a cached result equals a fresh one.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import sys
from pathlib import Path
from typing import Any

from flexdisassembly import signing
from flexdisassembly.agents.run_folder import POLICY_FILE
from flexdisassembly.io import atomic_write_json, jsonable

#: 3: the simulator's field is ``sim`` (was ``env``). An entry of version 2 has another
#: key, so it is never found: its result is recomputed (and the old file left unread).
CACHE_VERSION = 3
#: The largest cache entry read (one entry is a few kB).
MAX_ENTRY_BYTES = 1024 * 1024
_MAC_LABEL = "flexdisassembly eval cache entry"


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


def settings(test_text: str, episodes: int, seed: int, sim: str, task: dict[str, Any], digest: str) -> dict[str, Any]:
    return {"version": CACHE_VERSION, "policy_sha256": digest, "test": test_text, "episodes": int(episodes),
            "seed": int(seed), "sim": sim, "task": task}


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


def _mac(s: dict[str, Any], metrics: Any) -> str:
    """The HMAC binding ``metrics`` (as JSON values) to the settings ``s`` (so to its key)."""
    text = json.dumps({"settings": jsonable(s), "metrics": jsonable(metrics)}, sort_keys=True)
    return signing.mac(text.encode(), _MAC_LABEL)


def read_entry(path: Path, s: dict[str, Any]) -> dict[str, Any] | None:
    """The cached metrics if ``path`` is this user's entry for exactly these settings."""
    try:
        if path.stat().st_size > MAX_ENTRY_BYTES:
            return None
        entry = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError):
        return None
    if not isinstance(entry, dict) or entry.get("settings") != json.loads(json.dumps(s)):
        return None
    metrics, tag = entry.get("metrics"), entry.get("hmac")
    if not isinstance(metrics, dict) or not isinstance(tag, str):
        return None
    try:
        valid = hmac.compare_digest(tag, _mac(s, metrics))
    except signing.SigningKeyError:  # a key open to others: refused, with how to mend it
        raise
    except OSError:  # no key and none can be made (read-only home): nothing is trusted
        return None
    return restore_nan(metrics) if valid else None


def write_entry(path: Path, s: dict[str, Any], metrics: dict[str, Any], about: dict[str, Any]) -> bool:
    """Cache ``metrics`` (atomic, with its HMAC); False, after one line on stderr, where the
    folder cannot be written (read-only, full, not ours): the result stands uncached."""
    try:
        atomic_write_json(path, {**about, "settings": s, "metrics": metrics, "hmac": _mac(s, metrics)})
        return True
    except signing.SigningKeyError:
        raise
    except OSError as exc:
        print(f"eval cache: not written, {str(path.parent)!r} is not writable ({exc.strerror or exc}); "
              "the result is not cached", file=sys.stderr)
        return False
