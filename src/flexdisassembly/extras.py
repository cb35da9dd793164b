"""Optional pieces (pip extras, OS libraries): checked before a command starts work.

The core install (numpy, gymnasium, matplotlib, ...) runs the env, the scripted
controllers and the figures; training, the robot and tuning need extras. A command
checks what it needs first and, if something is missing, stops with one line naming
the extra or the OS package (:class:`MissingPiece`), instead of a traceback, or of
twelve failed jobs in ``reproduce``.
"""

from __future__ import annotations

import importlib.util

from flexdisassembly.robot import render

#: The torch caveat, said where a user installs SB3: PyPI's Linux torch is the CUDA build.
TORCH_CPU = ("torch from PyPI is the multi-GB CUDA build on Linux; for the CPU wheel first run "
             "pip install torch --index-url https://download.pytorch.org/whl/cpu")

#: feature -> (modules it imports, the extra that installs them, what it is for)
FEATURES: dict[str, tuple[tuple[str, ...], str, str]] = {
    "sb3": (("stable_baselines3", "torch"), "rl", "the SB3 backend (--backend sb3)"),
    "jax": (("jax", "jaxlib", "optax"), "jax", "the JAX backend (--backend jax)"),
    "mujoco": (("mujoco",), "mujoco", "the simulated robot (MuJoCo)"),
    "video": (("imageio", "PIL"), "mujoco", "writing videos"),
    "mp4": (("imageio_ffmpeg",), "mujoco", "writing .mp4 videos"),
    "tune": (("optuna", "sqlalchemy"), "tune", "flexdis tune (Optuna)"),
    "ray": (("ray",), "tune", "--executor ray"),
    "onnx": (("onnx",), "onnx", "flexdis export (ONNX graphs)"),
    "onnxruntime": (("onnxruntime",), "onnx", "running .onnx policies"),
    "ros": (("rclpy", "diagnostic_msgs"), "ros", "running the ROS 2 nodes"),
}

#: top-level module -> extra, for a ModuleNotFoundError that no check caught.
MODULE_EXTRA = {m: extra for mods, extra, _ in FEATURES.values() for m in mods}
MODULE_EXTRA.update({"tensorboard": "rl", "tqdm": "rl", "optuna_dashboard": "tune",
                     "psycopg2": "tune", "tensorboardX": "jax"})
#: import name -> distribution name, where they differ.
DIST_NAME = {"stable_baselines3": "stable-baselines3", "PIL": "pillow", "imageio_ffmpeg": "imageio-ffmpeg",
             "psycopg2": "psycopg2-binary", "optuna_dashboard": "optuna-dashboard"}

GL_PACKAGES = {
    "egl": "libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri",
    "osmesa": "libosmesa6",
    "glfw": "libgl1 libglfw3 (and a display)",
}


class MissingPiece(RuntimeError):
    """An optional piece is not installed; the message is one line saying what to install."""


def install_hint(extra: str) -> str:
    hint = f"pip install 'flexdisassembly[{extra}]'"
    return f"{hint} ({TORCH_CPU})" if extra == "rl" else hint


def missing_modules(modules: tuple[str, ...] | list[str]) -> list[str]:
    """The modules of ``modules`` that cannot be imported here (without importing them)."""
    out = []
    for m in modules:
        try:
            found = importlib.util.find_spec(m) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            out.append(m)
    return out


def require(feature: str, why: str | None = None) -> None:
    """Raise :class:`MissingPiece` if ``feature`` (a key of :data:`FEATURES`) is not installed."""
    if feature not in FEATURES:
        raise ValueError(f"feature: unknown {feature!r}; allowed: {', '.join(FEATURES)}")
    modules, extra, what = FEATURES[feature]
    missing = missing_modules(modules)
    if missing:
        names = ", ".join(DIST_NAME.get(m, m) for m in missing)
        raise MissingPiece(f"{why or what} needs {names}, not installed: {install_hint(extra)}")


def require_backend(backend: str) -> None:
    """The training backend ``backend`` (``sb3`` or ``jax``) is installed."""
    require(backend, f"the {backend.upper() if backend == 'sb3' else 'JAX'} training backend (--backend {backend})")


def require_any_backend(what: str) -> None:
    """At least one training backend is installed (for ``reproduce`` without ``--backend``)."""
    if missing_modules(FEATURES["jax"][0]) and missing_modules(FEATURES["sb3"][0]):
        raise MissingPiece(f"{what} needs a training backend, none is installed: {install_hint('jax')} "
                           f"(the fast one, no torch), or {install_hint('rl')}")


def require_gl() -> None:
    """MuJoCo can render offscreen here (:func:`flexdisassembly.robot.render.gl_backend_available`),
    else one line naming the OS packages of the chosen ``MUJOCO_GL``."""
    import os

    require("mujoco", "rendering the robot")

    ok, reason = render.gl_backend_available()
    if not ok:
        backend = os.environ.get("MUJOCO_GL", "") or "egl"
        packages = GL_PACKAGES.get(backend, GL_PACKAGES["egl"] + " or " + GL_PACKAGES["osmesa"])
        reason = reason.strip().splitlines()[0] if reason.strip() else "no renderer"
        reason = reason if len(reason) <= 120 else reason[:117].rsplit(" ", 1)[0] + " ..."
        others = ", ".join(b for b in ("egl", "osmesa") if b != backend)
        raise MissingPiece(f"no offscreen OpenGL for MuJoCo ({reason}); install the OS packages {packages} "
                           f"(Debian/Ubuntu: sudo apt-get install {packages.split(' (')[0]}), or try MUJOCO_GL={others}")


def hint_for(exc: ModuleNotFoundError) -> str | None:
    """One line for a ``ModuleNotFoundError`` of an optional dependency, else None."""
    name = (exc.name or "").split(".")[0]
    extra = MODULE_EXTRA.get(name)
    if extra is None:
        return None
    return f"{DIST_NAME.get(name, name)} is not installed: {install_hint(extra)}"
