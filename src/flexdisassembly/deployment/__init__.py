"""Deployment: one policy interface, ONNX export and its runtime.

* :func:`load_policy` (also ``flexdisassembly.load_policy``) turns a run folder of either
  backend, ``pretrained:NAME``, a scripted controller's name, a ``policy.npz`` file or an
  exported ``.onnx`` file into a :class:`Policy` (``act(obs)``, ``reset()``);
* :func:`export_onnx` writes a run's policy as a self-contained ONNX graph
  (:mod:`flexdisassembly.deployment.onnx_export`), run by
  :class:`~flexdisassembly.deployment.onnx_policy.OnnxPolicy`.

Nothing here imports jax or torch; onnx/onnxruntime (extra ``[onnx]``) are imported only
by the functions that need them.
"""

from typing import Any

from flexdisassembly.deployment.onnx_export import export_onnx as _export
from flexdisassembly.deployment.policy import Policy, load_policy


def export_onnx(*args: Any, **kwargs: Any):
    """See :func:`flexdisassembly.deployment.onnx_export.export_onnx`."""
    return _export(*args, **kwargs)


__all__ = ["Policy", "export_onnx", "load_policy"]
