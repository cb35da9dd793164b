"""Code from data and integrity (issue 21): a stranger's checkpoint never runs without
--trust-checkpoint, the signing key is whole and private, an edited cache entry is not
trusted, a read-only run folder is still evaluable, and `evaluate` never merges runs."""

from __future__ import annotations

import base64
import json
import os
import pickle
import shutil
import stat
import zipfile
from pathlib import Path

import numpy as np
import pytest

from flexdisassembly import signing
from flexdisassembly.agents import RunConfig
from flexdisassembly.cli.main import main as cli
from trust_runs import fake_run


def error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err and "Traceback" not in "\n".join(err)
    return err[-1]


# -- checkpoints -----------------------------------------------------------------------------------
def payload_zip(marker: Path) -> bytes:
    """An SB3-looking model.zip whose ``data`` entry carries a pickle that writes ``marker``."""

    class Exploit:
        def __reduce__(self):
            return (exec, (f"open({str(marker)!r}, 'w').write('ran')",))

    data = {"policy_class": {":type:": "<class 'abc.ABCMeta'>",
                             ":serialized:": base64.b64encode(pickle.dumps(Exploit())).decode()}}
    path = marker.with_suffix(".zip")
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps(data))
    return path.read_bytes()


def victim(folder: Path, *, model_name: str, signatures: str = "{}") -> tuple[Path, RunConfig]:
    """A PPO run folder with a forged checkpoint after 256 of 512 steps (the issue's exploit)."""
    rc = RunConfig(algo="ppo", scenario="SS", steps=512, seed=0)
    folder.mkdir(parents=True)
    rc.save(folder)
    ck = folder / "checkpoint"
    ck.mkdir()
    (ck / "state.json").write_text(json.dumps({"num_timesteps": 256, "run": rc.to_dict()}))
    np.savez(ck / "vecnormalize.npz", mean=np.zeros(5), var=np.ones(5), count=np.asarray(1.0),
             epsilon=np.asarray(1e-8), clip_obs=np.asarray(10.0), norm_obs=np.asarray(True))
    (ck / "signatures.json").write_text(signatures)
    (ck / model_name).write_bytes(payload_zip(folder.parent / "marker"))
    return folder, rc


@pytest.mark.parametrize("model_name", ["model.zip.zip", "model.zip"])
def test_a_forged_checkpoint_never_runs_its_payload(tmp_path, capsys, model_name):
    pytest.importorskip("stable_baselines3")
    out, _ = victim(tmp_path / "victim", model_name=model_name)
    rc = cli(["train", "--config", str(out / "run.yaml"), "--out", str(out), "--quiet"])
    line = error_line(capsys)
    assert rc == 2 and not (tmp_path / "marker").exists()
    expected = "does not exist; the checkpoint is incomplete" if model_name == "model.zip.zip" else "not signed by this user"
    assert expected in line, line


def test_a_checkpoint_signed_with_another_key_is_refused(tmp_path, capsys, monkeypatch):
    pytest.importorskip("stable_baselines3")
    out, _ = victim(tmp_path / "victim", model_name="model.zip")
    monkeypatch.setenv("FLEXDIS_SIGNING_KEY", str(tmp_path / "other.key"))
    signing.sign(out / "checkpoint", ["model.zip"])  # the forger's own key
    monkeypatch.undo()
    assert cli(["train", "--config", str(out / "run.yaml"), "--out", str(out), "--quiet"]) == 2
    assert "not signed by this user" in error_line(capsys) and not (tmp_path / "marker").exists()


def test_trust_checkpoint_is_what_lets_it_run(tmp_path, capsys):
    """The control: with --trust-checkpoint the same folder is unpickled (so the tests
    above would see the marker if the guard failed)."""
    pytest.importorskip("stable_baselines3")
    out, _ = victim(tmp_path / "victim", model_name="model.zip")
    try:
        cli(["train", "--config", str(out / "run.yaml"), "--out", str(out), "--quiet", "--trust-checkpoint"])
    except Exception:  # noqa: BLE001  the payload is no real model: whatever SB3 does next
        pass
    capsys.readouterr()
    assert (tmp_path / "marker").exists()


def test_reproduce_sb3_job_refuses_a_forged_checkpoint(tmp_path):
    """`reproduce --backend sb3` trains through run_train_job: the same guard holds there."""
    pytest.importorskip("stable_baselines3")
    from flexdisassembly.experiments.jobs import TrainJob, run_train_job

    for name in ("model.zip.zip", "model.zip"):
        out, rc = victim(tmp_path / name / "runs" / "ppo-sb3" / "SS" / "seed_000", model_name=name)
        with pytest.raises((signing.UntrustedFileError, FileNotFoundError)):
            run_train_job(TrainJob(((rc, str(out)),)))
        assert not (out.parents[3] / "marker").exists()


# -- the signing key --------------------------------------------------------------------------------
def test_signing_key_is_created_whole_and_private(tmp_path, monkeypatch):
    key = tmp_path / "cfg" / "signing.key"
    monkeypatch.setenv("FLEXDIS_SIGNING_KEY", str(key))
    (tmp_path / "f").write_bytes(b"x")
    signing.sign(tmp_path, ["f"])
    assert len(key.read_bytes()) == signing.KEY_BYTES and stat.S_IMODE(key.stat().st_mode) == 0o600
    assert [p.name for p in key.parent.iterdir()] == ["signing.key"]  # no temporary left behind
    assert signing.read_trusted(tmp_path, ["f"], trust=False) == {"f": b"x"}


def test_a_failed_key_write_leaves_no_key(tmp_path, monkeypatch):
    key = tmp_path / "signing.key"
    monkeypatch.setenv("FLEXDIS_SIGNING_KEY", str(key))
    monkeypatch.setattr(signing.os, "fsync", lambda fd: (_ for _ in ()).throw(OSError(28, "No space left on device")))
    with pytest.raises(OSError, match="No space left"):
        signing.mac(b"x", "f")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("content, mode, expected", [
    (b"", 0o600, "holds 0 bytes; allowed: at least 16"),
    (b"short", 0o600, "holds 5 bytes"),
    (b"k" * 32, 0o666, "has mode 0666, open to other users; allowed: 0600"),
    (b"k" * 32, 0o640, "has mode 0640"),
])
def test_a_bad_signing_key_is_refused_in_one_line(tmp_path, monkeypatch, content, mode, expected):
    key = tmp_path / "signing.key"
    key.write_bytes(content)
    key.chmod(mode)
    monkeypatch.setenv("FLEXDIS_SIGNING_KEY", str(key))
    (tmp_path / "f").write_bytes(b"x")
    with pytest.raises(signing.SigningKeyError, match=expected) as err:
        signing.sign(tmp_path, ["f"])
    assert "\n" not in str(err.value)


def test_an_empty_signatures_file_verifies_nothing(tmp_path):
    (tmp_path / "model.zip").write_bytes(b"pickle")
    (tmp_path / "signatures.json").write_text("{}")
    with pytest.raises(signing.UntrustedFileError, match=r"\(model.zip\) not signed"):
        signing.read_trusted(tmp_path, ["model.zip", "replay_buffer.pkl"], trust=False)
    signing.sign(tmp_path, ["model.zip"])
    assert signing.read_trusted(tmp_path, ["model.zip", "replay_buffer.pkl"], trust=False) == {"model.zip": b"pickle"}
    (tmp_path / "model.zip").write_bytes(b"pickle2")  # changed after signing
    with pytest.raises(signing.UntrustedFileError):
        signing.read_trusted(tmp_path, ["model.zip"], trust=False)


# -- evaluate: one row per run family ------------------------------------------------------------------
def test_evaluate_keeps_runs_of_different_configs_apart(tmp_path, capsys):
    """The issue: two runs sharing algorithm, backend, scenario and seed were one row."""
    from flexdisassembly.evaluation.runs import evaluate_run

    a = fake_run(tmp_path / "ppo-memory", weights="random", hyperparameters={"gamma": 0.9})
    b = fake_run(tmp_path / "repro" / "seed_000")
    out = tmp_path / "e.json"
    assert cli(["evaluate", str(a), str(b), "--test", "OO", "--episodes", "4", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    data = json.loads(out.read_text())
    assert sorted(data["summary"]) == ["R1 | OO", "R2 | OO"]
    for label, run in (("R1", a), ("R2", b)):
        agg = data["summary"][f"{label} | OO"]
        alone = evaluate_run(run, "OO", 4)
        assert agg["seeds"] == 1 and agg["mean_reward"]["mean"] == pytest.approx(alone["mean_reward"])
        assert data["families"][label]["runs"] == [str(run)]
    assert data["summary"]["R1 | OO"]["mean_reward"]["mean"] != data["summary"]["R2 | OO"]["mean_reward"]["mean"]
    # the legend says what differs; no line of the output is wider than 160 columns
    assert "hyperparameters.gamma=0.9" in printed and "hyperparameters.gamma=0.99" in printed
    assert max(map(len, printed.splitlines())) <= 160
    assert sum("R1 | OO" in line for line in printed.splitlines()) == 2  # one line per table, never wrapped


def test_evaluate_groups_the_seeds_of_one_config_and_counts_a_copy_once(tmp_path, capsys):
    a = fake_run(tmp_path / "runs" / "s3", seed=3, weights="random")
    shutil.copytree(a, tmp_path / "runs" / "s3-copy")
    fake_run(tmp_path / "runs" / "s4", seed=4, weights="random")
    out = tmp_path / "e.json"
    assert cli(["evaluate", str(tmp_path / "runs"), "--episodes", "3", "--json", str(out)]) == 0
    capsys.readouterr()
    (agg,) = json.loads(out.read_text())["summary"].values()
    assert agg["seeds"] == 2


# -- the one checked policy reader -------------------------------------------------------------------
def _damaged(arrays: dict, damage: str) -> dict:
    a = dict(arrays)
    if damage == "obs_mean_inf":
        a["obs_mean"] = np.full(5, np.inf)
    elif damage == "obs_var_nan":
        a["obs_var"] = np.full(5, np.nan)
    elif damage == "obs_var_negative":
        a["obs_var"] = -np.ones(5)
    elif damage == "weights_nan":
        a["actor/1/w"] = np.full_like(a["actor/1/w"], np.nan)
    elif damage == "activation_sigmoid":
        a["activation"] = np.asarray("sigmoid")
    elif damage == "squash_unknown":
        a["squash"] = np.asarray("softsign")
    elif damage == "algo_unknown":
        a["algo"] = np.asarray("a2c")
    elif damage == "shapes_do_not_chain":
        a["actor/1/w"] = np.zeros((7, 3))
    elif damage == "four_actions":
        a["actor/1/w"], a["actor/1/b"] = np.zeros((4, 4)), np.zeros(4)
    elif damage == "missing_bias":
        del a["actor/1/b"]
    elif damage == "string_weights":
        a["actor/0/w"] = np.full((5, 4), "x")
    elif damage == "activation_array":
        a["activation"] = np.asarray(["tanh", "relu"])
    elif damage == "features_bad_json":
        a["features"] = np.asarray("{not json")
    elif damage == "features_wrong_dim":
        a["features"] = np.asarray(json.dumps({"type": "local_history", "history": 4}))
    return a


DAMAGES = ["obs_mean_inf", "obs_var_nan", "obs_var_negative", "weights_nan", "activation_sigmoid", "squash_unknown",
           "algo_unknown", "shapes_do_not_chain", "four_actions", "missing_bias", "string_weights", "activation_array",
           "features_bad_json", "features_wrong_dim"]


@pytest.mark.parametrize("damage", DAMAGES)
def test_every_reader_refuses_a_bad_policy_in_one_line(tmp_path, damage):
    """JAX run, SB3 run, plain .npz and ONNX export all go through one checked reader."""
    from flexdisassembly.agents import load_run_policy as load_agent
    from flexdisassembly.agents.policy_file import PolicyFileError
    from flexdisassembly.agents.sb3_export import load_sb3_policy
    from flexdisassembly.deployment import load_policy
    from flexdisassembly.deployment.onnx_export import policy_source
    from flexdisassembly.evaluation.runs import evaluate_run

    good = fake_run(tmp_path / "good", weights="random")
    with np.load(good / "policy.npz") as f:
        arrays = _damaged({k: f[k] for k in f.files}, damage)
    jax_run = fake_run(tmp_path / "jax", weights="random")
    np.savez(jax_run / "policy.npz", **arrays)
    sb3_run = tmp_path / "sb3"
    shutil.copytree(jax_run, sb3_run)
    (sb3_run / "run.yaml").write_text((sb3_run / "run.yaml").read_text().replace("backend: jax", "backend: sb3"))
    plain = tmp_path / "plain.npz"
    np.savez(plain, **arrays)
    readers = [lambda: load_agent(jax_run), lambda: load_sb3_policy(sb3_run), lambda: load_policy(str(plain)),
               lambda: load_policy(str(jax_run)), lambda: evaluate_run(jax_run, "SS", 2), lambda: policy_source(str(plain)),
               lambda: policy_source(str(jax_run))]
    for read in readers:
        with pytest.raises(PolicyFileError, match=r"^(policy|plain)\.npz: ") as err:
            read()
        assert "\n" not in str(err.value) and len(str(err.value)) < 400
    assert not (jax_run / "eval").exists()


def test_a_good_policy_still_reads_everywhere(tmp_path):
    from flexdisassembly.agents import load_run_policy as load_agent
    from flexdisassembly.agents.policy_file import read_policy

    run = fake_run(tmp_path / "run", weights="random")
    assert set(read_policy(run / "policy.npz")) >= {"algo", "actor/1/b"}
    assert load_agent(run)(np.zeros((2, 5), np.float32)).shape == (2, 3)


def test_shipped_policies_pass_the_checked_reader():
    from flexdisassembly.agents.policy_file import read_policy
    from flexdisassembly.agents.pretrained import list_pretrained, resolve_run_dir

    names = list_pretrained()
    assert names
    for name in names:
        read_policy(resolve_run_dir(f"pretrained:{name}") / "policy.npz")


# -- the evaluation cache -----------------------------------------------------------------------------
def test_an_edited_cache_entry_is_recomputed(tmp_path, capsys):
    """The issue: success_rate edited to 0.123 in eval/<key>.json was reported."""
    from flexdisassembly.evaluation.runs import cache_path, cached_metrics, evaluate_run

    run = fake_run(tmp_path / "run", weights="random")
    true = evaluate_run(run, "SS", 4)
    path = cache_path(run, "SS", 4)
    np.testing.assert_equal(cached_metrics(run, "SS", 4), true)
    entry = json.loads(path.read_text())
    entry["metrics"]["success_rate"] = 0.123
    path.write_text(json.dumps(entry))
    assert cached_metrics(run, "SS", 4) is None  # what the reproduce tables read: not trusted
    assert evaluate_run(run, "SS", 4)["success_rate"] == true["success_rate"] != 0.123
    assert json.loads(path.read_text())["metrics"]["success_rate"] == true["success_rate"]  # rewritten, signed
    assert cli(["evaluate", str(run), "--episodes", "4", "--json", str(tmp_path / "e.json")]) == 0
    capsys.readouterr()


def test_a_cache_entry_signed_by_another_key_is_not_trusted(tmp_path, monkeypatch):
    from flexdisassembly.evaluation.runs import cached_metrics, evaluate_run

    run = fake_run(tmp_path / "run", weights="random")
    evaluate_run(run, "SS", 4)
    monkeypatch.setenv("FLEXDIS_SIGNING_KEY", str(tmp_path / "other.key"))
    assert cached_metrics(run, "SS", 4) is None


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_run_folder_is_still_evaluable(tmp_path, capsys):
    from flexdisassembly.evaluation.runs import evaluate_run

    run = fake_run(tmp_path / "run", weights="random")
    fresh = evaluate_run(fake_run(tmp_path / "twin", weights="random"), "SS", 4)
    run.chmod(0o555)
    try:
        assert cli(["evaluate", str(run), "--episodes", "4", "--json", str(tmp_path / "e.json")]) == 0
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("eval cache: not written") and "not cached" in err[0]
        got = json.loads((tmp_path / "e.json").read_text())["runs"][str(run)]["SS"]
        assert got["success_rate"] == fresh["success_rate"] and got["mean_reward"] == pytest.approx(fresh["mean_reward"])
        assert evaluate_run(run, "SS", 4, keep_rollout=True)["episodes"] == 4
        capsys.readouterr()
        assert not (run / "eval").exists()
    finally:
        run.chmod(0o755)


def test_a_full_disk_skips_the_cache_write(tmp_path, capsys, monkeypatch):
    from flexdisassembly import io as fio
    from flexdisassembly.evaluation import cache as eval_cache
    from flexdisassembly.evaluation.runs import evaluate_run

    run = fake_run(tmp_path / "run", weights="random")

    def full(path, data):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(fio, "atomic_write_text", full)
    monkeypatch.setattr(eval_cache, "atomic_write_json", lambda path, data: full(path, data))
    assert evaluate_run(run, "SS", 4)["episodes"] == 4
    assert "No space left on device" in capsys.readouterr().err


def test_evaluate_on_a_read_only_file_system_says_so_in_one_line(tmp_path, capsys, monkeypatch):
    """As the issue saw it ([Errno 30] from the cache write), also where the tests run as root."""
    from flexdisassembly.evaluation import cache as eval_cache

    run = fake_run(tmp_path / "run", weights="random")

    def read_only(path, data):
        raise OSError(30, "Read-only file system", str(path))

    monkeypatch.setattr(eval_cache, "atomic_write_json", read_only)
    assert cli(["evaluate", str(run), "--episodes", "4"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "eval cache: not written" in err[0] and "Read-only file system" in err[0]


def test_an_edited_scripted_baseline_entry_is_recomputed(tmp_path):
    from types import SimpleNamespace

    from flexdisassembly.experiments.scripted import baseline_metrics, baseline_path

    proto = SimpleNamespace(out=tmp_path, episodes=3, test_seed=1_000_000)
    true = baseline_metrics(proto, "deg45", "SS")
    path = baseline_path(proto, "deg45", "SS")
    entry = json.loads(path.read_text())
    entry["metrics"]["success_rate"] = 0.123
    path.write_text(json.dumps(entry))
    assert baseline_metrics(proto, "deg45", "SS")["success_rate"] == true["success_rate"] != 0.123


def test_a_signed_sac_checkpoint_resumes_with_its_replay_buffer(tmp_path):
    """The verified bytes are what SB3 loads, the replay buffer included (BytesIO, no path)."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.callbacks import BaseCallback

    from flexdisassembly.agents import train

    class Interrupt(BaseCallback):
        def _on_step(self):
            if self.model.num_timesteps >= 600:
                raise KeyboardInterrupt
            return True

    rc = RunConfig(algo="sac", scenario="S", steps=900, seed=0, hyperparameters={"learning_starts": 100, "batch_size": 32})
    with pytest.raises(KeyboardInterrupt):
        train(rc, tmp_path, progress=False, checkpoint_every=256, callback=Interrupt())
    assert (tmp_path / "checkpoint" / "replay_buffer.pkl").is_file()
    result = train(rc, tmp_path, progress=False, checkpoint_every=256)
    assert result["resumed_from"] is not None and result["resumed_from"] >= 256 and result["steps"] >= 900


def test_a_key_of_another_user_is_refused(tmp_path, monkeypatch):
    key = tmp_path / "signing.key"
    monkeypatch.setenv("FLEXDIS_SIGNING_KEY", str(key))
    signing.mac(b"x", "f")  # creates it, ours
    monkeypatch.setattr(signing.os, "getuid", lambda: key.stat().st_uid + 1)
    with pytest.raises(signing.SigningKeyError, match="belongs to another user"):
        signing.mac(b"x", "f")


def test_evaluate_with_an_open_key_is_one_line_saying_how_to_mend_it(tmp_path, capsys, monkeypatch):
    key = tmp_path / "signing.key"
    key.write_bytes(b"k" * 32)
    key.chmod(0o666)
    monkeypatch.setenv("FLEXDIS_SIGNING_KEY", str(key))
    run = fake_run(tmp_path / "run", weights="random")
    assert cli(["evaluate", str(run), "--episodes", "2"]) == 2
    line = error_line(capsys)
    assert "signing key:" in line and "chmod 600" in line


def test_no_key_and_none_can_be_made_still_evaluates(tmp_path, capsys, monkeypatch):
    """A read-only home (the key cannot be created): evaluated, uncached, one line."""
    from flexdisassembly.evaluation.runs import evaluate_run

    run = fake_run(tmp_path / "run", weights="random")
    evaluate_run(run, "SS", 2)  # an entry signed with the usual key
    monkeypatch.setenv("FLEXDIS_SIGNING_KEY", str(tmp_path / "ro-home" / "signing.key"))
    monkeypatch.setattr(signing, "_create_key", lambda path: (_ for _ in ()).throw(OSError(30, "Read-only file system")))
    assert cli(["evaluate", str(run), "--episodes", "2"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "eval cache: not written" in err[0]


def test_export_sb3_policy_refuses_an_unsigned_model(tmp_path):
    pytest.importorskip("stable_baselines3")
    from flexdisassembly.agents.sb3_backend import export_sb3_policy

    run = tmp_path / "run"
    run.mkdir()
    RunConfig(algo="ppo", scenario="SS", steps=64, seed=0).save(run)
    (run / "model.zip").write_bytes(payload_zip(tmp_path / "marker"))
    (run / "signatures.json").write_text("{}")
    with pytest.raises(signing.UntrustedFileError, match=r"run folder: .*\(model.zip\) not signed"):
        export_sb3_policy(run)
    assert not (tmp_path / "marker").exists()


def test_a_cache_entry_of_the_env_era_is_recomputed_not_read(tmp_path):
    """The cache key's simulator field is ``sim`` (version 3): an entry written under the
    old ``env`` field (version 2), even validly signed, is never found; the result is fresh."""
    from flexdisassembly.evaluation import cache as eval_cache
    from flexdisassembly.evaluation.runs import cache_path, evaluate_run

    run = fake_run(tmp_path / "run", weights="random")
    new = eval_cache.settings("S", 4, 1_000_000, "analytic", {}, eval_cache.policy_digest(run))
    assert new["version"] == 3 and new["sim"] == "analytic" and "env" not in new
    fresh = evaluate_run(run, "SS", 4)
    entry = json.loads(cache_path(run, "SS", 4).read_text())
    assert entry["settings"]["sim"] == "analytic" and entry["sim"] == "analytic" and "env" not in entry["settings"]
    old = {**{k: v for k, v in entry["settings"].items() if k != "sim"}, "version": 2, "env": "analytic"}
    eval_cache.write_entry(run / "eval" / f"{eval_cache.key(old)}.json", old, {**fresh, "success_rate": 0.123}, {})
    assert evaluate_run(run, "SS", 4)["success_rate"] == fresh["success_rate"] != 0.123
