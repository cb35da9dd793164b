"""Which bytes this user wrote: HMAC signatures of pickles and of cached results.

SB3's ``model.zip`` (cloudpickle inside) and replay buffers (pickle) run code when
loaded. Training writes them only into its own checkpoints and signs them with a key
kept in the user's config folder (``~/.config/flexdisassembly/signing.key``, mode 0600;
``FLEXDIS_SIGNING_KEY`` names another file). Resuming reads each file's bytes once,
checks their signature and hands those very bytes to SB3 (:func:`read_trusted`), so
what is verified is what is opened: never a name SB3 would resolve differently
(``model.zip.zip``), never a file the signatures do not list. A folder from elsewhere
needs the explicit ``trust=True`` (``flexdis train --trust-checkpoint``). Evaluation
never reads these files (:mod:`flexdisassembly.agents.sb3_export`); it signs its cache
entries with the same key (:func:`mac`).

The key is created atomically (a complete temporary file linked into place), so a full
disk leaves no key rather than an empty one; an empty or short key, or one that other
users can read or write, is refused with one line saying how to mend it.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
import stat
from pathlib import Path

from flexdisassembly.io import atomic_write_json

SIGNATURE_FILE = "signatures.json"
KEY_BYTES = 32
#: Shortest key accepted (a key written by another tool may be shorter than ours).
MIN_KEY_BYTES = 16
#: The largest signatures.json read (it lists a few names).
MAX_SIGNATURES_BYTES = 64 * 1024


class UntrustedFileError(PermissionError):
    """A pickle-bearing file without a valid signature of this user."""


class SigningKeyError(PermissionError):
    """A signing key that is empty, too short, or open to other users."""


def key_path() -> Path:
    env = os.environ.get("FLEXDIS_SIGNING_KEY")
    if env:
        return Path(env)
    base = Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config")
    return base / "flexdisassembly" / "signing.key"


def _create_key(path: Path) -> None:
    """Write a fresh key to a private temporary file, then link it into place (no-op if
    another process got there first): the key file is either absent or whole."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(secrets.token_bytes(KEY_BYTES))
            fh.flush()
            os.fsync(fh.fileno())
        try:
            os.link(tmp, path)
        except FileExistsError:  # another process created it meanwhile: use theirs
            pass
    finally:
        os.unlink(tmp)


def _key() -> bytes:
    path = key_path()
    if not path.exists():
        _create_key(path)
    st = path.stat()
    if st.st_mode & 0o077:
        raise SigningKeyError(f"signing key: {str(path)!r} has mode {stat.S_IMODE(st.st_mode):04o}, open to other users; "
                              f"allowed: 0600 (run: chmod 600 {path}) or delete it to make a new one")
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        raise SigningKeyError(f"signing key: {str(path)!r} belongs to another user (uid {st.st_uid}); delete it to make a new one")
    key = path.read_bytes()
    if len(key) < MIN_KEY_BYTES:
        raise SigningKeyError(f"signing key: {str(path)!r} holds {len(key)} bytes; allowed: at least {MIN_KEY_BYTES} "
                              "(delete it to make a new one; what it signed must then be re-made or trusted)")
    return key


def mac(data: bytes, label: str) -> str:
    """The HMAC-SHA256 of ``data`` under this user's key, bound to ``label`` (a file name)."""
    m = hmac.new(_key(), label.encode(), hashlib.sha256)
    m.update(data)
    return m.hexdigest()


def sign(folder: str | Path, names: list[str]) -> Path:
    """Sign the existing files ``names`` of ``folder`` (``signatures.json``)."""
    folder = Path(folder)
    sigs = {n: mac((folder / n).read_bytes(), n) for n in names if (folder / n).is_file()}
    return atomic_write_json(folder / SIGNATURE_FILE, sigs)


def _signatures(folder: Path) -> dict:
    path = folder / SIGNATURE_FILE
    try:
        if path.stat().st_size > MAX_SIGNATURES_BYTES:
            return {}
        sigs = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return sigs if isinstance(sigs, dict) else {}


def read_trusted(folder: str | Path, names: list[str], trust: bool, what: str = "checkpoint") -> dict[str, bytes]:
    """The bytes of each existing file of ``names`` (exactly ``folder/name``), each one
    listed in ``signatures.json`` with this user's valid signature; any other is refused
    (:class:`UntrustedFileError`) unless ``trust``. Load the returned bytes, not the path."""
    folder = Path(folder)
    blobs = {n: (folder / n).read_bytes() for n in names if (folder / n).is_file()}
    if trust:
        return blobs
    sigs = _signatures(folder)
    bad = [n for n, data in blobs.items() if not isinstance(sigs.get(n), str) or not hmac.compare_digest(sigs[n], mac(data, n))]
    if bad:
        raise UntrustedFileError(
            f"{what}: {str(folder)!r} holds pickles ({', '.join(bad)}) not signed by this user's flexdisassembly; "
            f"loading them could run code. Delete the folder's {what}, or pass --trust-checkpoint if you trust where it came from"
        )
    return blobs
