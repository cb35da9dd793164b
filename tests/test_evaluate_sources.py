"""``flexdis evaluate`` of what the README offers besides a JAX run: an exported ``.onnx``
file, and an SB3 run folder on a machine without torch (its ``policy.npz``, numpy only)."""

import json
import subprocess
import sys
import textwrap

import pytest

from flexdisassembly.cli.main import main

BLOCK_TORCH = textwrap.dedent("""
    import sys
    for name in ("torch", "stable_baselines3"):
        sys.modules[name] = None  # import torch -> ImportError, as on the README's [jax] install
    from flexdisassembly.cli.main import main
    sys.exit(main(sys.argv[1:]))
""")


def _metrics(path, key):
    runs = json.loads(path.read_text())["runs"]
    (entry,) = [v for k, v in runs.items() if k.endswith(key)]
    return entry


def test_an_exported_onnx_file_is_evaluated_like_its_run_folder(tmp_path, capsys):
    pytest.importorskip("onnxruntime")
    out = tmp_path / "universal.onnx"
    assert main(["export", "pretrained:universal", "--out", str(out)]) == 0
    args = ["--test", "k=1500,phi=60", "--test", "SS", "--episodes", "8", "--json", str(tmp_path / "e.json")]
    assert main(["evaluate", "pretrained:universal", str(out), *args]) == 0
    assert "universal.onnx (onnx)" in capsys.readouterr().out
    folder, onnx = _metrics(tmp_path / "e.json", "universal"), _metrics(tmp_path / "e.json", "universal.onnx")
    for test in ("k=1500,phi=60", "SS"):
        a, b = folder[test], onnx[test]
        assert a["success_rate"] == b["success_rate"] and a["episodes"] == b["episodes"] == 8
        for key in ("mean_reward", "force_ratio_ideal", "force_ratio_deg45", "steps_to_extraction"):
            assert b[key] == pytest.approx(a[key], rel=1e-4), key  # the same task (metadata), actions within 1e-5


def test_an_onnx_file_with_the_shield_and_a_missing_one(tmp_path, capsys):
    pytest.importorskip("onnxruntime")
    out = tmp_path / "u.onnx"
    assert main(["export", "pretrained:universal", "--out", str(out)]) == 0
    assert main(["evaluate", str(out), "--test", "k=1500,phi=60", "--episodes", "4", "--shield", "300",
                 "--json", str(tmp_path / "e.json")]) == 0
    m = _metrics(tmp_path / "e.json", "u.onnx")["k=1500,phi=60"]
    assert m["shield_limit"] == 300.0 and m["max_force"] <= 300.0 + 1e-6
    capsys.readouterr()
    assert main(["evaluate", str(tmp_path / "missing.onnx")]) == 2
    assert "missing.onnx" in capsys.readouterr().err


def test_an_sb3_run_folder_is_evaluated_without_torch(tmp_path):
    pytest.importorskip("stable_baselines3")
    from flexdisassembly.agents import RunConfig, train
    from flexdisassembly.evaluation.evaluate import evaluate_policy
    from flexdisassembly.evaluation.runs import evaluation_config

    run = tmp_path / "sb3"
    rc = RunConfig(algo="ppo", scenario="S", steps=1_024, seed=0, backend="sb3")
    train(rc, run)
    res = subprocess.run([sys.executable, "-c", BLOCK_TORCH, "evaluate", str(run), "--test", "UO", "--episodes", "6",
                          "--json", str(tmp_path / "e.json")], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    got = _metrics(tmp_path / "e.json", "sb3")["UO"]
    from flexdisassembly.agents import load_run_policy

    # here (torch installed) the same numbers, computed afresh, not read from the cache the subprocess wrote
    expected = evaluate_policy(load_run_policy(run), "UO", 6, config=evaluation_config(rc))[0]
    assert got["episodes"] == 6
    for key in ("success_rate", "mean_reward", "force_ratio_ideal"):
        assert got[key] == pytest.approx(expected[key], rel=1e-12), key
