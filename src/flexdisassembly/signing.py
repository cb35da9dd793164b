"""Which pickles this user wrote: HMAC signatures of the files only training resumes from.

SB3's ``model.zip`` (cloudpickle inside) and replay buffers (pickle) run code when
loaded. Training writes them only into its own checkpoints and signs them with a key
kept in the user's config folder (``~/.config/flexdisassembly/signing.key``, mode 0600;
``FLEXDIS_SIGNING_KEY`` names another file). Resuming loads them only when the signature
verifies, i.e. this user's flexdisassembly wrote exactly these bytes; a folder from
elsewhere needs the explicit ``trust=True`` (``flexdis train --trust-checkpoint``).
Evaluation never reads these files (:mod:`flexdisassembly.agents.sb3_export`).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
from pathlib import Path

from flexdisassembly.io import atomic_write_json

SIGNATURE_FILE = "signatures.json"


class UntrustedFileError(PermissionError):
    """A pickle-bearing file without a valid signature of this user."""


def key_path() -> Path:
    env = os.environ.get("FLEXDIS_SIGNING_KEY")
    if env:
        return Path(env)
    base = Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config")
    return base / "flexdisassembly" / "signing.key"


def _key() -> bytes:
    path = key_path()
    try:
        return path.read_bytes()
    except FileNotFoundError:
        pass
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:  # another process created it meanwhile
        return path.read_bytes()
    with os.fdopen(fd, "wb") as fh:
        fh.write(secrets.token_bytes(32))
    return path.read_bytes()


def _digest(path: Path, key: bytes) -> str:
    mac = hmac.new(key, path.name.encode(), hashlib.sha256)
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            mac.update(block)
    return mac.hexdigest()


def sign(folder: str | Path, names: list[str]) -> Path:
    """Sign the existing files ``names`` of ``folder`` (``signatures.json``)."""
    folder = Path(folder)
    key = _key()
    sigs = {n: _digest(folder / n, key) for n in names if (folder / n).is_file()}
    return atomic_write_json(folder / SIGNATURE_FILE, sigs)


def verified(folder: str | Path, names: list[str]) -> bool:
    """Whether every existing file of ``names`` carries this user's valid signature."""
    folder = Path(folder)
    try:
        sigs = json.loads((folder / SIGNATURE_FILE).read_text())
    except (OSError, ValueError):
        return False
    if not isinstance(sigs, dict):
        return False
    key = _key()
    for n in names:
        if (folder / n).is_file():
            if not isinstance(sigs.get(n), str) or not hmac.compare_digest(sigs[n], _digest(folder / n, key)):
                return False
    return True


def require_trusted(folder: str | Path, names: list[str], trust: bool, what: str = "checkpoint") -> None:
    """Refuse to unpickle ``names`` unless signed by this user or ``trust`` is given."""
    if trust or verified(folder, names):
        return
    raise UntrustedFileError(
        f"{what}: {str(folder)!r} holds pickles ({', '.join(n for n in names if (Path(folder) / n).is_file())}) "
        "not signed by this user's flexdisassembly; loading them could run code. Delete the folder's "
        f"{what}, or pass --trust-checkpoint if you trust where it came from"
    )
