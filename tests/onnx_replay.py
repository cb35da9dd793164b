"""Replay recorded episodes through an exported policy with numpy and onnxruntime alone.

``python onnx_replay.py MODEL.onnx OBS.npy OUT.npy``: OBS holds observations
``(E, T, 5)``; the actions ``(E, T, 3)`` go to OUT. The state tensors come from the
model's ``flexdisassembly.state`` metadata: their initial values at the first step, then
each call's ``next_state_*`` fed back, as a controller in any language would run the file.
Prints ``FLEXDIS_IMPORTED True|False``: whether any module of the project was imported
(it must not be: the graph is the whole policy).
"""

import json
import sys

import numpy as np
import onnxruntime as ort


def main(model: str, obs_file: str, out_file: str) -> None:
    session = ort.InferenceSession(model, providers=["CPUExecutionProvider"])
    layout = json.loads(session.get_modelmeta().custom_metadata_map.get("flexdisassembly.state", "[]"))
    obs = np.load(obs_file).astype(np.float32)
    n = obs.shape[0]
    state = {s["input"]: np.full([n if d == "N" else d for d in s["shape"]], s["initial"], s["dtype"]) for s in layout}
    names = [o.name for o in session.get_outputs()]
    assert names == ["action"] + [s["output"] for s in layout], names
    actions = []
    for t in range(obs.shape[1]):
        action, *next_state = session.run(None, {"obs": obs[:, t], **state})
        state = {s["input"]: v for s, v in zip(layout, next_state)}
        actions.append(action)
    np.save(out_file, np.stack(actions, axis=1))
    print("FLEXDIS_IMPORTED", any(m.split(".")[0] == "flexdisassembly" for m in sys.modules))


if __name__ == "__main__":
    main(*sys.argv[1:4])
