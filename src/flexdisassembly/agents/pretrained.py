"""Policies shipped inside the package, used by the name ``pretrained:NAME``.

Each one is a finished JAX-format run folder (``run.yaml``, ``result.json``,
``policy.npz``) with its evaluation card (``card.md``, written by
``studies/pretrained_card.py``) in ``flexdisassembly/data/pretrained/<NAME>/``.
The text ``pretrained:NAME`` is accepted wherever a run folder is
(:func:`flexdisassembly.agents.load_run_policy`, ``flexdis evaluate``, ``flexdis render``,
``flexdis disassemble --local-planner``): :func:`resolve_run_dir` turns it into the
folder. The package directory is read-only by contract: evaluations of a shipped
policy are not cached (:func:`is_packaged` tells the evaluation code so).
"""

from __future__ import annotations

from pathlib import Path

#: The prefix that names a shipped policy instead of a run folder.
PREFIX = "pretrained:"
CARD_FILE = "card.md"


class PretrainedError(ValueError):
    """An unknown shipped policy name."""


def pretrained_root() -> Path:
    """The folder holding the shipped policies (inside the installed package)."""
    return Path(__file__).resolve().parent.parent / "data" / "pretrained"


def list_pretrained() -> list[str]:
    """Names of the shipped policies (folders with a ``run.yaml``; not ``.``-hidden ones
    being written), sorted."""
    root = pretrained_root()
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if not p.name.startswith(".") and (p / "run.yaml").is_file())


def pretrained_path(name: str) -> Path:
    """The run folder of the shipped policy ``name``; unknown names are refused with the list."""
    names = list_pretrained()
    if name not in names:
        raise PretrainedError(
            f"pretrained: unknown policy {name!r}; available: {', '.join(names) if names else 'none in this install'}"
        )
    return pretrained_root() / name


def is_pretrained_spec(spec: object) -> bool:
    """Whether ``spec`` is the text ``pretrained:NAME``."""
    return isinstance(spec, str) and spec.startswith(PREFIX)


def resolve_run_dir(spec: str | Path) -> Path:
    """A run folder from ``pretrained:NAME`` or a path (returned as it is)."""
    if is_pretrained_spec(spec):
        return pretrained_path(str(spec)[len(PREFIX):])
    return Path(spec)


def is_packaged(run_dir: str | Path) -> bool:
    """Whether ``run_dir`` is a shipped policy's folder (never written into)."""
    try:
        return Path(run_dir).resolve().is_relative_to(pretrained_root())
    except OSError:
        return False


def card_summary(name: str) -> str:
    """The one-line summary of a shipped policy's card (its first paragraph line after the YAML header)."""
    card = pretrained_path(name) / CARD_FILE
    if not card.is_file():
        return "(no card)"
    text = card.read_text()
    if text.startswith("---\n") and "\n---\n" in text[3:]:
        text = text[text.index("\n---\n", 3) + 5:]  # the metadata header (studies/pretrained_card.py)
    for line in text.splitlines():
        line = line.strip()
        if line and not line.startswith(("#", "<!--")):
            return line
    return "(empty card)"


__all__ = ["PREFIX", "PretrainedError", "card_summary", "is_packaged", "is_pretrained_spec", "list_pretrained",
           "pretrained_path", "pretrained_root", "resolve_run_dir"]
