"""An exported ``.onnx`` policy as a batched policy: onnxruntime and the graph's state.

The graph is the whole policy (:mod:`flexdisassembly.deployment.onnx_export`): a
memoryless one maps ``obs`` to ``action``; one with features also takes its previous
state tensors and returns the next ones, which this class keeps between calls, as any
controller running the file would. ``reset(n)`` sets the state to its initial value (the
model's ``flexdisassembly.state`` metadata) for ``n`` new episodes.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.deployment.onnx_export import META_FEATURES, META_HORIZON, META_STATE, META_TASK
from flexdisassembly.extras import require


def initial_state(layout: list[dict[str, Any]], n: int) -> dict[str, np.ndarray]:
    """The state inputs of ``layout`` (the ``flexdisassembly.state`` metadata) for ``n`` new episodes."""
    return {s["input"]: np.full([n if d == "N" else int(d) for d in s["shape"]], float(s["initial"]), s["dtype"])
            for s in layout}


class OnnxPolicy:
    """``reset(n)`` / ``__call__(obs (n, 5), info) -> actions (n, 3)`` from a ``.onnx`` file.

    Args:
        path: the exported file (``flexdis export``).
        threads: onnxruntime intra-op threads (1: one core, the policies are tiny).
    """

    def __init__(self, path: str | Path, threads: int = 1):
        require("onnxruntime")
        import onnxruntime as ort

        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"policy: {str(path)!r} does not exist")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads)
        opts.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # noqa: BLE001  onnxruntime's InvalidProtobuf, Fail, InvalidGraph ...
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ValueError(f"policy: {path.name} is not a readable ONNX model ({reason})") from None
        meta = self.session.get_modelmeta().custom_metadata_map
        self.spec = json.loads(meta[META_FEATURES]) if meta.get(META_FEATURES) else None
        self.horizon = int(meta.get(META_HORIZON, "50"))
        self.layout = json.loads(meta.get(META_STATE, "[]"))
        self.task = json.loads(meta.get(META_TASK, "{}"))  # the run's task settings (those not default)
        inputs = self.session.get_inputs()
        if inputs[0].name != "obs" or inputs[0].shape[1] != 5 or len(inputs) != 1 + len(self.layout):
            raise ValueError(f"policy: {path.name} takes {[(i.name, i.shape) for i in inputs]}, not obs [N, 5] and "
                             f"its state: exported by an older flexdisassembly (features outside the graph); "
                             f"export it again with flexdis export")
        self.input_dim = 5
        self.name = path.name
        self.state: dict[str, np.ndarray] = {}

    def reset(self, n: int) -> None:
        self.state = initial_state(self.layout, int(n))

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        obs = np.ascontiguousarray(obs, dtype=np.float32)
        if self.layout and not self.state:
            self.reset(len(obs))
        elif self.layout and len(self.state["state_t"]) != len(obs):
            raise ValueError(f"obs: a batch of {len(obs)} rows, but the state holds {len(self.state['state_t'])}; "
                             f"call reset({len(obs)}) first")
        action, *next_state = self.session.run(None, {"obs": obs, **self.state})
        self.state = {s["input"]: value for s, value in zip(self.layout, next_state)}
        return action
