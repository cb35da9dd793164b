"""``flexdis export RUN --out FILE.onnx``: a trained policy as a self-contained ONNX graph."""

from __future__ import annotations

from flexdisassembly.cli.options import out_path
from flexdisassembly.deployment.onnx_export import export_onnx


def register(sub) -> None:
    p = sub.add_parser("export", help="export a trained policy (run folder, pretrained:NAME, policy.npz) to ONNX")
    p.add_argument("run", help="run folder (either agent backend), pretrained:NAME, or a policy.npz file")
    p.add_argument("--out", type=out_path(), required=True, help="the .onnx file to write")
    p.set_defaults(func=run)


def run(args) -> int:
    info = export_onnx(args.run, args.out)  # a missing onnx: one line, from flexdis's MissingPiece handler
    if info["features"] is None:
        inputs = "input obs [N, 5] = [ex, ey, ez, F, d] -> output action [N, 3] in [-1, 1]"
    else:
        state = ", ".join(info["inputs"][1:])
        inputs = (f"inputs obs [N, 5] and the {info['features']['type']} features' state ({state}; "
                  "initial: zeros, state_t = -1) -> outputs action [N, 3] in [-1, 1] and next_state_*")
    print(f"wrote {info['out']} ({info['bytes']:,} bytes, {info['algo']}): {inputs}")
    return 0
