"""One policy interface for every kind of policy this project has, and the one
name -> policy resolver: the CLI (``evaluate``, ``render``, ``disassemble``), the door
planner's local planner and the ROS 2 controller all turn a name into a policy here.

:func:`load_policy` accepts

* a run folder of either backend, or ``pretrained:NAME`` (through
  :func:`flexdisassembly.agents.load_run_policy`; numpy only);
* a scripted controller by name (:data:`flexdisassembly.baselines.CONTROLLERS`):
  ``force_feedback`` needs nothing but the observation; ``ideal`` and ``deg45`` are
  *privileged*: they steer by the element's true extraction angle, which they read from
  ``info["phi_deg"]`` or from ``phi_deg=`` given here (on a real cell: the angle the
  door's model says);
* a ``policy.npz`` file (:class:`~flexdisassembly.agents.policy_file.NumpyPolicy`, the
  one numpy player of the policy-file format);
* an exported ``.onnx`` file (:class:`~flexdisassembly.deployment.onnx_policy.OnnxPolicy`,
  needs onnxruntime).

and returns a :class:`Policy`: ``act(obs)`` for one observation ``[ex, ey, ez, F, d]``
(shape ``(5,)`` -> ``(3,)``) or a batch (``(n, 5)`` -> ``(n, 3)``), ``reset()`` at the
start of each extraction (policies with memory: features, the force-feedback search).
A :class:`Policy` is also a batched policy of :mod:`flexdisassembly.evaluation`
(``reset(n)``, ``policy(obs, info)``), so it can be evaluated, shielded and exported alike.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.agents import load_run_policy
from flexdisassembly.agents.policy_file import load_npz_policy
from flexdisassembly.agents.pretrained import is_pretrained_spec, resolve_run_dir
from flexdisassembly.baselines.controllers import CONTROLLERS, make_controller
from flexdisassembly.deployment.onnx_policy import OnnxPolicy
from flexdisassembly.task import TaskConfig

PRIVILEGED = ("ideal", "deg45")
__all__ = ["PRIVILEGED", "Policy", "load_policy", "run_label"]


class Policy:
    """A batched policy with a per-observation ``act``.

    Args:
        batched: anything with ``reset(n)`` and ``__call__(obs (n, 5), info) -> (n, 3)``.
        name: shown in tables and logs.
        kind: ``scripted``, ``agent``, ``npz`` or ``onnx``.
        info: fixed ``info`` entries handed to the policy on every call (``phi_deg`` for
            a privileged controller).
    """

    def __init__(self, batched: Any, name: str, kind: str, info: dict[str, Any] | None = None):
        self.batched = batched
        self.name = name
        self.kind = kind
        self.info = dict(info or {})
        self._n: int | None = None

    def __repr__(self) -> str:
        return f"Policy({self.name!r}, kind={self.kind!r})"

    def reset(self, n: int = 1) -> None:
        """Forget the last extraction (memory, search state) for a batch of ``n``."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n: must be an integer >= 1, got {n!r}")
        self.batched.reset(int(n))
        self._n = int(n)

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if self._n is None:
            self.reset(obs.shape[0])
        elif obs.shape[0] != self._n:
            raise ValueError(f"obs: a batch of {obs.shape[0]} rows, but the policy was reset for {self._n}; "
                             f"call reset({obs.shape[0]}) first")
        merged = {k: np.broadcast_to(np.asarray(v, dtype=np.float64), (obs.shape[0],)) for k, v in self.info.items()}
        merged.update(info or {})
        return np.asarray(self.batched(obs, merged), dtype=np.float32).reshape(obs.shape[0], 3)

    def act(self, obs: Any, info: dict[str, Any] | None = None) -> np.ndarray:
        """Action(s) in [-1, 1]^3 for one observation ``(5,)`` or a batch ``(n, 5)``."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim == 1:
            if obs.shape != (5,):
                raise ValueError(f"obs: one observation has shape (5,) [ex, ey, ez, F, d], got {obs.shape}")
            one = None if info is None else {k: np.atleast_1d(v) for k, v in info.items()}
            return self(obs[None, :], one)[0]
        if obs.ndim != 2 or obs.shape[1] != 5:
            raise ValueError(f"obs: a batch has shape (n, 5) [ex, ey, ez, F, d], got {obs.shape}")
        return self(obs, info)


def load_policy(spec: Any, *, config: TaskConfig | None = None, phi_deg: float | None = None,
                field: str = "policy") -> Policy:
    """The :class:`Policy` named by ``spec`` (see the module docstring for the forms).

    Args:
        spec: run folder, ``pretrained:NAME``, controller name, ``.npz`` or ``.onnx`` file,
            or a :class:`Policy` (returned as is).
        config: task settings of scripted controllers (step size, horizon; docs/task.md's).
        phi_deg: the element's extraction angle for ``ideal``/``deg45`` (else they read
            ``info["phi_deg"]`` at every call).
        field: the option or parameter ``spec`` came from, named in the error of a name
            that is none of the forms (``--local-planner``, ``policy``).
    """
    if isinstance(spec, Policy):
        return spec
    cfg = config or TaskConfig()
    text = str(spec)
    if phi_deg is not None and text not in PRIVILEGED:
        raise ValueError(f"phi_deg: only the privileged controllers ({', '.join(PRIVILEGED)}) take it, not {text!r}")
    if text in CONTROLLERS:
        info = {} if phi_deg is None else {"phi_deg": float(phi_deg)}
        return Policy(make_controller(text, cfg), text, "scripted", info)
    path = Path(text)
    if path.suffix == ".onnx":
        return Policy(OnnxPolicy(path), path.name, "onnx")
    if path.suffix == ".npz":
        return Policy(load_npz_policy(path, cfg.horizon), path.name, "npz")
    if not is_pretrained_spec(text) and not path.is_dir():
        raise FileNotFoundError(f"{field}: {text!r} is neither a run folder, pretrained:NAME, a .npz/.onnx file, "
                                f"nor a scripted controller ({', '.join(CONTROLLERS)})")

    batched = load_run_policy(text)  # features (if any) applied by the run's own policy, with its horizon
    return Policy(batched, getattr(batched, "name", None) or path.name or text, "agent")


def run_label(policy: Policy, spec: Any) -> str:
    """How tables and the door run's JSON name ``policy`` (loaded from ``spec``): a run
    folder by its folder's name (``pretrained:universal`` -> ``universal``; an SB3 run
    ``algo:folder``), anything else by :attr:`Policy.name`."""
    if policy.kind != "agent":
        return policy.name
    return getattr(policy.batched, "name", None) or resolve_run_dir(str(spec)).name

