"""An exported ``.onnx`` policy as a batched policy: onnxruntime plus the small numpy
runtime that features need.

A memoryless graph maps the raw observation to the action and nothing else runs. A
graph with features (metadata ``flexdisassembly.features``) takes the feature vector;
this class keeps the feature state (:mod:`flexdisassembly.agents.features`: the last
positions and forces, the heading) between calls, feeds the graph and turns its action
back to the world frame. ``reset(n)`` starts new episodes.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.agents.features import make_features
from flexdisassembly.extras import require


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
        self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        meta = self.session.get_modelmeta().custom_metadata_map
        spec_text = meta.get("flexdisassembly.features", "")
        self.spec = json.loads(spec_text) if spec_text else None
        self.features = make_features(self.spec, int(meta.get("flexdisassembly.horizon", "50")))
        self.input = self.session.get_inputs()[0].name
        self.input_dim = int(self.session.get_inputs()[0].shape[1])
        self.name = path.name
        self._fresh = True

    def reset(self, n: int) -> None:
        self._fresh = True

    def net(self, x: np.ndarray) -> np.ndarray:
        """The graph alone: inputs ``(n, input_dim)`` -> actions ``(n, 3)``."""
        return self.session.run(None, {self.input: np.ascontiguousarray(x, dtype=np.float32)})[0]

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if self.features is None:
            return self.net(obs)
        x = self.features.reset(obs) if self._fresh else self.features.push(obs)
        self._fresh = False
        return self.features.to_world(self.net(x))
