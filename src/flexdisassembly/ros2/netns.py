"""Run ROS 2 processes in a fresh network namespace that holds only loopback.

DDS discovers peers by multicast on every interface; inside ``unshare -n`` (with ``lo``
brought up) and with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` no packet can leave the
machine. ``flexdis ros2 demo`` and the tests start their processes this way.
"""

from __future__ import annotations

import os
import shutil
import subprocess

ENV_FLAG = "FLEXDIS_NETNS"  # set inside the namespace this module made


def _prefix(flags: str) -> list[str]:
    return ["unshare", flags, "sh", "-c", 'ip link set lo up && exec "$@"', "sh"]


def namespace_flags() -> tuple[str | None, str]:
    """(``unshare`` flags that work here, or None; the reason when none does)."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return None, "needs unshare (util-linux) and ip (iproute2) to make a loopback-only network namespace"
    errors = []
    for flags in ("-n", "-rn"):  # as root; else through a user namespace
        try:
            out = subprocess.run(_prefix(flags) + ["true"], capture_output=True, text=True, timeout=20)
        except (OSError, subprocess.TimeoutExpired) as exc:
            errors.append(f"unshare {flags}: {exc}")
            continue
        if out.returncode == 0:
            return flags, ""
        errors.append(f"unshare {flags}: {out.stderr.strip() or out.returncode}")
    return None, "cannot make a network namespace here (" + "; ".join(errors) + ")"


def inside() -> bool:
    return os.environ.get(ENV_FLAG) == "1"


def isolated_env(env: dict[str, str] | None = None) -> dict[str, str]:
    out = dict(os.environ if env is None else env)
    out["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    out[ENV_FLAG] = "1"
    return out


def isolated_command(argv: list[str]) -> list[str]:
    """``argv`` wrapped to run in a new loopback-only network namespace."""
    flags, reason = namespace_flags()
    if flags is None:
        raise RuntimeError(reason)
    return _prefix(flags) + list(argv)
