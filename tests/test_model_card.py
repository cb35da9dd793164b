"""The shipped policies' model cards: a YAML metadata header that a model hub reads, and
that says what the card's own table says."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from flexdisassembly.agents.pretrained import card_summary, list_pretrained, pretrained_path
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.envs import ENV_ID

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "studies" / "pretrained_card.py"
NAMES = list_pretrained()


def _split(text: str) -> tuple[dict, str]:
    assert text.startswith("---\n")
    head, body = text[4:].split("\n---\n", 1)
    return yaml.safe_load(head), body


def _table(body: str) -> dict[tuple[str, str], dict[str, str]]:
    """Every per-scenario row of the card's table, by (set, scenario): column title -> cell."""
    all_lines = body.splitlines()
    first = next(i for i, line in enumerate(all_lines) if line.startswith("|"))
    lines = []  # the first table only (title row, |---|, rows); a sim-gap section's tables follow it
    for line in all_lines[first:]:
        if not line.startswith("|"):
            break
        lines.append(line)
    titles = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = {}
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] != "all":
            rows[(cells[0], cells[1])] = dict(zip(titles, cells))
    return rows


def test_every_shipped_policy_is_checked_here():
    assert {"universal", "ppo_paper_OO"} <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_card_header_parses_and_matches_the_cards_table(name):
    meta, body = _split((pretrained_path(name) / "card.md").read_text())
    rc = RunConfig.load(pretrained_path(name))
    assert meta["library_name"] == "flexdisassembly" and meta["env_id"] == ENV_ID
    assert {ENV_ID, rc.algo, rc.backend, "reinforcement-learning"} <= set(meta["tags"])
    (model,) = meta["model-index"]
    assert model["name"] == f"pretrained:{name}"
    table = _table(body)
    assert len(table) == len(model["results"]) >= 14  # table2's 5 and heldout's 9 scenarios
    columns = {"success_rate": "success", "mean_reward": "mean reward", "force_ratio_ideal": "force / ideal",
               "success_rate_noise": "success, 2% noise"}
    for result in model["results"]:
        assert result["dataset"]["type"] == ENV_ID
        row = table[(result["dataset"]["name"].split()[-1], result["dataset"]["config"])]
        metrics = {m["type"]: m["value"] for m in result["metrics"]}
        assert set(metrics) == set(columns)
        for key, title in columns.items():
            assert metrics[key] == float(row[title]), (result["dataset"]["config"], key)
    assert body.lstrip().startswith(f"# pretrained:{name}")
    assert card_summary(name) == body.lstrip().splitlines()[2]  # the summary line, not the header


def test_header_only_rewrites_the_header_alone_and_is_stable(tmp_path):
    name = "ppo_paper_OO"
    shutil.copytree(pretrained_path(name), tmp_path / name)
    card = tmp_path / name / "card.md"
    meta, body = _split(card.read_text())
    card.write_text(body.lstrip("\n"))  # a card from before the header
    r = subprocess.run([sys.executable, str(SCRIPT), "--header-only", "--name", name, "--dest", str(tmp_path)],
                       capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 0, r.stderr
    assert card.read_text() == (pretrained_path(name) / "card.md").read_text()
    bad = subprocess.run([sys.executable, str(SCRIPT), "--header-only", "--name", "nothere", "--dest", str(tmp_path)],
                         capture_output=True, text=True, timeout=120, check=False)
    assert bad.returncode != 0 and "nothere" in bad.stderr
