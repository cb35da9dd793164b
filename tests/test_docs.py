"""The docs hold: every repository path and shipped config name that README.md or a
docs/*.md cites exists, and no doc cites a file outside the repository (SPEC.md) or a
path of the machine it was written on."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "flexdisassembly"
DATA = PACKAGE / "data"
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: Folders a repository path starts with: the checkout's own, and the package's (docs
#: write `envs/vector.py` for `src/flexdisassembly/envs/vector.py`).
TOP = ("src", "docs", "tests", "studies", "benchmarks", ".ci", "configs")
PACKAGE_DIRS = tuple(p.name for p in PACKAGE.iterdir() if p.is_dir() and not p.name.startswith("_"))
PATH = re.compile(r"(?<![\w./:$-])((?:%s)/[\w./-]*[\w])" % "|".join(re.escape(t) for t in TOP + PACKAGE_DIRS))
#: What a command writes (RUN_DIR/..., runs/..., figures/x.png as an output) is not a repository path.
PLACEHOLDER = re.compile(r"[A-Z]{3,}|<|\*|\{")


def _doc_ids(docs):
    return [str(d.relative_to(ROOT)) for d in docs]


def cited_paths(text: str) -> set[str]:
    return {m.group(1).rstrip(".") for m in PATH.finditer(text) if not PLACEHOLDER.search(m.group(1))}


def exists(path: str, doc: Path | None = None) -> bool:
    """At the checkout's root, in the package, or beside the doc (a Markdown link)."""
    path = path.rstrip("/")
    candidates = [ROOT / path, PACKAGE / path] + ([doc.parent / path] if doc else [])
    return any(c.exists() for c in candidates)


@pytest.mark.parametrize("doc", DOCS, ids=_doc_ids(DOCS))
def test_every_cited_repository_path_exists(doc):
    text = doc.read_text(encoding="utf-8")
    # folders commands write: `flexdis fields --out figures`, `flexdis tune`'s study folder
    outputs = {"figures", "tuning/ppo-OO"}
    missing = sorted(p for p in cited_paths(text) if p not in outputs and not exists(p, doc))
    assert not missing, f"{doc.name} cites paths that do not exist: {missing}"


def test_the_path_finder_finds_paths():
    found = cited_paths("see `envs/vector.py`, docs/task.md and configs/agents/ppo.yaml; RUN_DIR/tb; runs/x")
    assert found == {"envs/vector.py", "docs/task.md", "configs/agents/ppo.yaml"}
    assert exists("envs/vector.py") and exists("docs/task.md") and not exists("configs/agents/ppo.yaml")


SHIPPED = {
    "agent config": (re.compile(r"--config[ =]([a-z][\w]*)\b(?![.=/])"), DATA / "agents", ".yaml"),
    "pretrained policy": (re.compile(r"pretrained:([a-z][\w]*)"), DATA / "pretrained", ""),
    "door": (re.compile(r"--door[ =]([a-z][\w]*)\b(?![./])"), DATA / "doors", ".yaml"),
}


@pytest.mark.parametrize("doc", DOCS, ids=_doc_ids(DOCS))
def test_every_cited_shipped_config_exists(doc):
    text = doc.read_text(encoding="utf-8")
    missing = []
    for kind, (pattern, folder, suffix) in SHIPPED.items():
        for name in set(pattern.findall(text)):
            if not (folder / f"{name}{suffix}").exists():
                missing.append(f"{kind} {name!r}")
    assert not missing, f"{doc.name} names shipped configs that do not exist: {sorted(missing)}"


@pytest.mark.parametrize("doc", DOCS, ids=_doc_ids(DOCS))
def test_no_doc_cites_spec_md_or_a_machine_path(doc):
    text = doc.read_text(encoding="utf-8")
    assert "SPEC.md" not in text, f"{doc.name} cites SPEC.md, which is not part of the project"
    machine = sorted(set(re.findall(r"(?<![\w.])/(?:work|tmp|home|root|Users|mnt)/[\w./-]+", text)))
    assert not machine, f"{doc.name} names paths of a machine: {machine}"
