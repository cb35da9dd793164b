"""The package's import graph: no cycles, no import against the layer order
(docs/architecture.md), and lazy internal imports only where they say why; no module
re-exporting another's names (one home per name) and no function over 80 lines.

The graph is read from the source with ``ast`` (nothing is imported), in two parts:
module-level imports (run when the module is imported: these must not form a cycle) and
imports inside functions (run later: they may not form a cycle either once hoisted, and
they must respect the layers just the same). ``from pkg import name`` is an edge to the
submodule ``pkg.name`` if there is one, else to ``pkg`` (its ``__init__``); the implicit
import of a module's parent packages is not an edge (as in import-linter), and imports
under ``if TYPE_CHECKING:`` are left out (never run).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE = "flexdisassembly"
SRC = Path(__file__).resolve().parents[1] / "src"

#: The layer order, top to bottom. A module may import from its own top-level package
#: (e.g. ``planning.grasp`` from ``planning.door_config``) and from any layer below its
#: own; names in one layer are siblings and do not import each other. ``__init__`` is
#: the package's own facade (``flexdisassembly/__init__.py``: the env registration,
#: ``load_policy``, ``__version__``).
LAYERS: tuple[tuple[str, ...], ...] = (
    ("cli",),
    ("ros2",),
    ("tuning", "benchmarking"),
    ("experiments",),
    ("__init__",),
    ("planning", "evaluation"),
    ("deployment",),  # the one name -> policy resolver, used by the planner and evaluation
    ("safety",),
    ("agents",),
    ("baselines",),
    ("observation",),  # the agent-side features: both backends, baselines, deployment and tuning read them
    ("envs", "extras"),
    ("robot", "figures"),
    ("scenarios",),
    ("task",),
    ("rewards",),
    ("physics",),
    ("signing",),
    ("io", "validation", "progress", "runlock", "_array"),
)

#: Modules in which an import inside a function must say why it is lazy (a ``# lazy: ...``
#: comment on its line or just above its block of imports): a heavy optional dependency
#: (MuJoCo, JAX, torch, Ray, ...) behind it. The whole package: every top-level name of
#: :data:`LAYERS` (``__init__`` is the package's own ``__init__.py``).
LAZY_MUST_SAY_WHY = tuple(name for layer in LAYERS for name in layer)
#: Packages exempt from the rule above (none: kept as the place to name one, with its reason).
LAZY_EXEMPT: tuple[str, ...] = ()
#: Where a ``# lazy`` import's target is not checked for weight (none).
HEAVY_CHECK_EXEMPT: tuple[str, ...] = ()

#: Third-party packages too heavy (or too optional) to import at start-up: an internal
#: import inside a function is justified where its target pulls one of them in at import.
HEAVY = ("jax", "jaxlib", "optax", "mujoco", "torch", "stable_baselines3", "ray", "optuna", "sqlalchemy", "rclpy",
         "onnx", "onnxruntime", "matplotlib", "imageio", "PIL", "tensorboardX", "tensorboard")
#: Targets that may stay lazy although importing them pulls no heavy package in yet: the JAX
#: backend's facade defers JAX to the first call, and a caller must set ``XLA_FLAGS`` first.
LAZY_FOR_XLA_FLAGS = ("agents.jax_backend",)


@dataclass(frozen=True)
class Edge:
    src: str
    dst: str
    line: int
    lazy: bool  # inside a function

    def __str__(self) -> str:
        return f"{self.src} -> {self.dst} (line {self.line}{', inside a function' if self.lazy else ''})"


def modules(src: Path = SRC) -> dict[str, tuple[Path, bool]]:
    """Every module of the package: dotted name -> (file, is a package)."""
    out = {}
    for path in sorted((src / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(src).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_pkg else parts)] = (path, is_pkg)
    return out


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def import_edges(mods: dict[str, tuple[Path, bool]]) -> list[Edge]:
    """Every import of one package module by another, from the source."""
    def owner(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    edges: list[Edge] = []
    for name, (path, is_pkg) in mods.items():
        def visit(node: ast.AST, lazy: bool) -> None:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, ast.If) and _is_type_checking(child):
                    for sub in child.orelse:
                        visit(sub, lazy)
                    continue
                targets: list[str] = []
                if isinstance(child, ast.Import):
                    targets = [a.name for a in child.names]
                elif isinstance(child, ast.ImportFrom):
                    base = child.module or ""
                    if child.level:
                        pkg = name if is_pkg else name.rpartition(".")[0]
                        for _ in range(child.level - 1):
                            pkg = pkg.rpartition(".")[0]
                        base = f"{pkg}.{base}" if base else pkg
                    targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in child.names]
                for t in targets:
                    if t == PACKAGE or t.startswith(PACKAGE + "."):
                        dst = owner(t)
                        if dst and dst != name:
                            edges.append(Edge(name, dst, child.lineno, lazy))
                inner = lazy or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
                visit(child, inner)

        visit(ast.parse(path.read_text(), str(path)), False)
    return edges


def find_cycle(edges: list[Edge]) -> list[str] | None:
    """One cycle of the graph (``[a, b, ..., a]``), or None (iterative DFS)."""
    graph: dict[str, list[str]] = {}
    for e in edges:
        graph.setdefault(e.src, []).append(e.dst)
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    for root in sorted(graph):
        if state.get(root):
            continue
        stack = [(root, iter(sorted(set(graph.get(root, ())))))]
        path = [root]
        state[root] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                state[node] = 2
                stack.pop()
                path.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            elif not state.get(nxt):
                state[nxt] = 1
                path.append(nxt)
                stack.append((nxt, iter(sorted(set(graph.get(nxt, ()))))))
    return None


def top_package(module: str) -> str:
    """``flexdisassembly.planning.grasp`` -> ``planning``; the package itself -> ``__init__``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def layer_of(layers: tuple[tuple[str, ...], ...]) -> dict[str, int]:
    return {name: i for i, names in enumerate(layers) for name in names}


def against_layers(edges: list[Edge], layers: tuple[tuple[str, ...], ...]) -> list[str]:
    """Every edge that goes up the layer order, or sideways between two siblings; one
    line each, naming the edge and both layers. A package missing from ``layers`` is
    reported too (a new package needs its place)."""
    rank = layer_of(layers)
    out = []
    for e in edges:
        a, b = top_package(e.src), top_package(e.dst)
        if a == b:
            continue
        for pkg in (a, b):
            if pkg not in rank:
                out.append(f"{pkg}: not in the layer order (tests/test_architecture.py LAYERS), imported by {e}")
        if a in rank and b in rank and rank[b] <= rank[a]:
            how = "up" if rank[b] < rank[a] else "sideways"
            out.append(f"{e} goes {how}: {a} is layer {rank[a]} {layers[rank[a]]}, {b} is layer {rank[b]} {layers[rank[b]]}")
    return sorted(set(out))


@pytest.fixture(scope="module")
def graph() -> tuple[dict[str, tuple[Path, bool]], list[Edge]]:
    mods = modules()
    return mods, import_edges(mods)


def test_the_graph_is_read(graph):
    mods, edges = graph
    assert len(mods) > 100 and "flexdisassembly.planning.grasp" in mods
    names = {(e.src, e.dst) for e in edges if not e.lazy}
    assert ("flexdisassembly.planning.scene", "flexdisassembly.planning.seal") in names
    assert any(e.lazy for e in edges)  # imports inside functions are seen, and kept apart


def test_no_cycle_among_module_level_imports(graph):
    _, edges = graph
    cycle = find_cycle([e for e in edges if not e.lazy])
    assert cycle is None, "import cycle (module level): " + " -> ".join(cycle)


def test_no_cycle_once_every_import_is_hoisted(graph):
    """Imports inside functions hide no cycle either: each could move to the top."""
    _, edges = graph
    cycle = find_cycle(edges)
    assert cycle is None, "import cycle (counting imports inside functions): " + " -> ".join(cycle)


def test_no_import_against_the_layer_order(graph):
    _, edges = graph
    bad = against_layers(edges, LAYERS)
    assert not bad, "imports against the layer order (docs/architecture.md):\n" + "\n".join(bad)


def test_every_package_has_a_layer(graph):
    mods, _ = graph
    rank = layer_of(LAYERS)
    missing = sorted({top_package(m) for m in mods} - set(rank))
    assert not missing, f"packages with no place in LAYERS: {missing}"


def _short(module: str) -> str:
    """``flexdisassembly.planning.grasp`` -> ``planning.grasp``; the package itself -> ``__init__``."""
    return module[len(PACKAGE) + 1:] or "__init__"


def _says_lazy(mods: dict[str, tuple[Path, bool]], e: Edge) -> bool:
    """A ``# lazy`` comment on the import's line or on the imports and comments just above it."""
    lines = mods[e.src][0].read_text().splitlines()
    i = e.line - 1
    near = [lines[i]]
    while i > 0 and lines[i - 1].strip().startswith(("#", "from ", "import ")):
        i -= 1
        near.append(lines[i])
    return any("# lazy" in line for line in near)


def silent_lazy_imports(mods: dict[str, tuple[Path, bool]], edges: list[Edge]) -> list[str]:
    """Imports inside functions of :data:`LAZY_MUST_SAY_WHY` modules with no ``# lazy`` comment."""
    silent = []
    for e in edges:
        short = _short(e.src)
        if not e.lazy or short.startswith(LAZY_EXEMPT) or not any(
                short == m or short.startswith(m + ".") for m in LAZY_MUST_SAY_WHY):
            continue
        if not _says_lazy(mods, e):
            silent.append(str(e))
    return silent


def third_party_imports(mods: dict[str, tuple[Path, bool]]) -> dict[str, set[str]]:
    """module -> the top-level names of the non-package modules it imports at module level
    (``import x.y`` and ``from x.y import z`` -> ``x``; not inside functions, not under
    ``if TYPE_CHECKING:``)."""
    out: dict[str, set[str]] = {}
    for name, (path, _) in mods.items():
        found: set[str] = set()

        def visit(node: ast.AST) -> None:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                    continue
                if isinstance(child, ast.If) and _is_type_checking(child):
                    for sub in child.orelse:
                        visit(sub)
                    continue
                if isinstance(child, ast.Import):
                    found.update(a.name.split(".")[0] for a in child.names)
                elif isinstance(child, ast.ImportFrom) and not child.level and child.module:
                    found.add(child.module.split(".")[0])
                visit(child)

        visit(ast.parse(path.read_text(), str(path)))
        out[name] = found - {PACKAGE}
    return out


def heavy_at_import(mods: dict[str, tuple[Path, bool]], edges: list[Edge]) -> dict[str, set[str]]:
    """module -> the :data:`HEAVY` packages importing it pulls in (its module-level closure,
    read from the source; each package's ``__init__`` counted as imported with it)."""
    direct = {m: names & set(HEAVY) for m, names in third_party_imports(mods).items()}
    deps: dict[str, set[str]] = {m: set() for m in mods}
    for e in edges:
        if not e.lazy:
            deps[e.src].add(e.dst)
    for m in mods:  # importing a.b.c runs a/__init__ and a/b/__init__ first
        parts = m.split(".")
        deps[m].update(".".join(parts[:i]) for i in range(1, len(parts)) if ".".join(parts[:i]) in mods)
    out = {}
    for m in mods:
        seen, stack = {m}, [m]
        while stack:
            for d in deps[stack.pop()] - seen:
                seen.add(d)
                stack.append(d)
        out[m] = set().union(*(direct[s] for s in seen))
    return out


def unjustified_lazy_imports(mods: dict[str, tuple[Path, bool]], edges: list[Edge]) -> list[str]:
    """Imports inside functions that say ``# lazy`` although their target pulls in no
    :data:`HEAVY` package (they belong at the top of the module)."""
    heavy = heavy_at_import(mods, edges)
    bad = []
    for e in edges:
        if not e.lazy or _short(e.src).startswith(HEAVY_CHECK_EXEMPT) or heavy[e.dst]:
            continue
        if any(_short(e.dst) == m or _short(e.dst).startswith(m + ".") for m in LAZY_FOR_XLA_FLAGS):
            continue
        if _says_lazy(mods, e):
            bad.append(f"{e}: {_short(e.dst)} imports none of {', '.join(HEAVY)} at import")
    return bad


def test_lazy_internal_imports_say_why(graph):
    silent = silent_lazy_imports(*graph)
    assert not silent, "imports inside functions without a '# lazy: why' comment:\n" + "\n".join(silent)


def test_lazy_internal_imports_have_a_heavy_target(graph):
    bad = unjustified_lazy_imports(*graph)
    assert not bad, "lazy imports of light modules (hoist them to the top):\n" + "\n".join(bad)


def test_the_heavy_modules_are_found(graph):
    heavy = heavy_at_import(*graph)
    assert "jax" in heavy[f"{PACKAGE}.agents.jax_backend.ppo"] and "optuna" in heavy[f"{PACKAGE}.tuning.sampler"]
    assert "rclpy" in heavy[f"{PACKAGE}.ros2.sim"]
    for light in ("", ".cli.main", ".deployment.policy", ".envs.mujoco_env", ".agents.sb3_backend"):
        assert not heavy[PACKAGE + light], (PACKAGE + light, heavy[PACKAGE + light])


CLI_START_UP = """
import contextlib, io, sys
from flexdisassembly.cli.main import build_parser, main
build_parser()
with contextlib.redirect_stdout(io.StringIO()):
    assert main(["pretrained"]) == 0
print(" ".join(sorted(m for m in {heavy} if m in sys.modules)))
"""


def test_cli_start_up_imports_no_heavy_package():
    """``flexdis --help`` and ``flexdis pretrained`` (every command's parser is built) import
    none of :data:`HEAVY`: each command imports its heavy pieces when it runs."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, "-c", CLI_START_UP.format(heavy=HEAVY)], capture_output=True, text=True,
                       env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "", f"flexdis start-up imported: {r.stdout.strip()}"


# -- the checks can fail: a synthetic graph -------------------------------------------------
def _edges(*pairs: tuple[str, str], lazy: bool = False) -> list[Edge]:
    return [Edge(f"{PACKAGE}.{a}", f"{PACKAGE}.{b}", 1, lazy) for a, b in pairs]


def test_self_check_finds_a_cycle():
    edges = _edges(("planning.door", "planning.seal"), ("planning.seal", "planning.grasp"),
                   ("planning.grasp", "planning.door"), ("planning.scene", "planning.seal"))
    cycle = find_cycle(edges)
    assert cycle is not None and cycle[0] == cycle[-1] and len(cycle) == 4
    assert set(cycle) == {f"{PACKAGE}.planning.{m}" for m in ("door", "seal", "grasp")}
    assert find_cycle(edges[1:]) is None
    assert find_cycle(_edges(("a", "b"), ("b", "a"), lazy=True)) is not None


def test_self_check_finds_upward_and_sideways_imports():
    layers = (("cli",), ("experiments",), ("planning", "evaluation"), ("envs",), ("robot",))
    edges = _edges(("cli.main", "experiments.jobs"), ("robot.video", "envs.extraction"),
                   ("planning.local_planner", "evaluation.runs"), ("envs.mujoco_env", "robot.model"),
                   ("experiments.jobs", "experiments.plan"), ("envs.x", "nowhere.y"))
    bad = against_layers(edges, layers)
    assert any("robot.video -> flexdisassembly.envs.extraction (line 1) goes up" in b for b in bad), bad
    assert any("planning.local_planner" in b and "sideways" in b for b in bad), bad
    assert any(b.startswith("nowhere: not in the layer order") for b in bad), bad
    assert len(bad) == 3, bad


def test_self_check_reads_imports_from_source(tmp_path):
    pkg = tmp_path / PACKAGE
    (pkg / "envs").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "envs" / "__init__.py").write_text("from flexdisassembly.envs import a\n")
    (pkg / "envs" / "a.py").write_text("from . import b\n\ndef f():\n    from flexdisassembly import robot\n")
    (pkg / "envs" / "b.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from flexdisassembly.envs import a\n")
    (pkg / "robot.py").write_text("import flexdisassembly.envs.a\n")
    edges = import_edges(modules(tmp_path))
    got = {(e.src[len(PACKAGE) + 1:], e.dst[len(PACKAGE) + 1:] if e.dst != PACKAGE else "", e.lazy) for e in edges}
    assert got == {("envs", "envs.a", False), ("envs.a", "envs.b", False), ("envs.a", "robot", True),
                   ("robot", "envs.a", False)}
    assert find_cycle([e for e in edges if not e.lazy]) is None
    assert find_cycle(edges) == [f"{PACKAGE}.envs.a", f"{PACKAGE}.robot", f"{PACKAGE}.envs.a"]


def test_self_check_finds_a_silent_lazy_import(tmp_path):
    pkg = tmp_path / PACKAGE / "planning"
    pkg.mkdir(parents=True)
    (tmp_path / PACKAGE / "__init__.py").write_text("")
    (tmp_path / PACKAGE / "robot.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def f():\n    from flexdisassembly import robot\n\n\n"
                              "def g():\n    # lazy: MuJoCo\n    from flexdisassembly import robot\n")
    mods = modules(tmp_path)
    edges = import_edges(mods)
    assert silent_lazy_imports(mods, edges) == [f"{PACKAGE}.planning.a -> {PACKAGE}.robot (line 2, inside a function)"]
    # g's '# lazy' is unjustified while robot imports nothing heavy, justified once it imports mujoco
    assert [b.split(":")[0] for b in unjustified_lazy_imports(mods, edges)] == [
        f"{PACKAGE}.planning.a -> {PACKAGE}.robot (line 7, inside a function)"]
    (tmp_path / PACKAGE / "robot.py").write_text("import mujoco\n")
    assert unjustified_lazy_imports(mods, edges) == []
    (tmp_path / PACKAGE / "robot.py").write_text("def f():\n    import mujoco\n")
    assert heavy_at_import(mods, edges)[f"{PACKAGE}.robot"] == set()


# -- one home per name: no re-exports outside the ``__init__`` facades -----------------------
#: Modules that re-export today and whose owners move the names to one home (issue 25):
#: the owner empties this list as those branches merge. Each entry: module -> why it waits.
REEXPORT_ALLOWED: dict[str, str] = {}


def _package_of(name: str, is_pkg: bool) -> str:
    return name if is_pkg else name.rpartition(".")[0]


def reexports(name: str, path: Path, is_pkg: bool) -> list[str]:
    """The names module ``name`` re-exports, one line each. A re-export is a name bound at
    module level from another package module (``from flexdisassembly.x import n``, or
    ``alias = n`` of such a name) that is listed in the module's ``__all__`` or never read
    in the module: the module passes it on instead of using it. ``__init__`` facades may."""
    if is_pkg:
        return []
    tree = ast.parse(path.read_text(), str(path))
    bound: dict[str, tuple[str, int]] = {}  # local name -> (where from, line)
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = _package_of(name, is_pkg)
                for _ in range(node.level - 1):
                    pkg = pkg.rpartition(".")[0]
                base = f"{pkg}.{base}" if base else pkg
            if base == PACKAGE or base.startswith(PACKAGE + "."):
                for a in node.names:
                    bound[a.asname or a.name] = (f"{_short(base)}.{a.name}", node.lineno)
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Name) and node.value.id in bound:
            for t in node.targets:
                if isinstance(t, ast.Name) and not t.id.startswith("_"):
                    bound[t.id] = (bound[node.value.id][0], node.lineno)
    listed: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            listed = {e.value for e in getattr(node.value, "elts", ()) if isinstance(e, ast.Constant)}
    read = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
    out = []
    for local, (origin, line) in sorted(bound.items()):
        if local in listed or local not in read:
            why = "listed in __all__" if local in listed else "never used here"
            out.append(f"{_short(name)}:{line}: {local} re-exports {origin} ({why}); import it from its home")
    return out


def test_no_module_re_exports_another_modules_names(graph):
    mods, _ = graph
    bad = [line for name, (path, is_pkg) in mods.items() if _short(name) not in REEXPORT_ALLOWED
           for line in reexports(name, path, is_pkg)]
    assert not bad, "re-exports (callers import from the real home; docs/architecture.md):\n" + "\n".join(bad)


def test_the_re_export_allow_list_holds_only_re_exporters(graph):
    """An entry that no longer re-exports is taken off the list (so it cannot hide a new one)."""
    mods, _ = graph
    stale = [m for m in REEXPORT_ALLOWED if f"{PACKAGE}.{m}" in mods
             and not reexports(f"{PACKAGE}.{m}", *mods[f"{PACKAGE}.{m}"])]
    assert not stale, f"take these off REEXPORT_ALLOWED (they re-export nothing now): {stale}"


#: What the old ``planning/door.py`` was: a module of re-exports (and an alias, as ``envs/backends.py``).
_SHIM = """from flexdisassembly.planning.door_config import DoorConfig, Element
from flexdisassembly.planning.grasp import grasp_points, seal_height
from flexdisassembly.envs.simulators import SIMULATORS, simulator_factory
ENV_BACKENDS = SIMULATORS
__all__ = ["DoorConfig", "grasp_points", "ENV_BACKENDS"]


def f(x: Element):
    return simulator_factory(x)
"""


def test_self_check_finds_re_exports(tmp_path):
    (tmp_path / "door.py").write_text(_SHIM)
    got = reexports(f"{PACKAGE}.planning.door", tmp_path / "door.py", False)
    assert [g.split(" re-exports")[0] for g in got] == [
        "planning.door:1: DoorConfig", "planning.door:4: ENV_BACKENDS", "planning.door:2: grasp_points",
        "planning.door:2: seal_height"], got
    assert any("grasp_points re-exports planning.grasp.grasp_points (listed in __all__)" in g for g in got)
    assert any("ENV_BACKENDS re-exports envs.simulators.SIMULATORS (listed in __all__)" in g for g in got)
    assert any("seal_height re-exports planning.grasp.seal_height (never used here)" in g for g in got)
    assert reexports(f"{PACKAGE}.planning", tmp_path / "door.py", True) == []  # a facade may
    (tmp_path / "uses.py").write_text("from flexdisassembly.planning.grasp import grasp_points\n\n"
                                      "def f(c):\n    return grasp_points(c)\n")
    assert reexports(f"{PACKAGE}.planning.cell", tmp_path / "uses.py", False) == []


# -- functions that fit on a screen ---------------------------------------------------------
MAX_FUNCTION_LINES = 80
#: Functions over the limit whose split is another branch's work; the owner empties this at merge.
LONG_ALLOWED = (
)


def long_functions(mods: dict[str, tuple[Path, bool]], limit: int = MAX_FUNCTION_LINES) -> list[tuple[str, int]]:
    """Every function or method (nested ones too) longer than ``limit`` lines, from its
    ``def`` (decorators left out) to its last line, docstring and comments included."""
    out = []
    for name, (path, _) in mods.items():
        def visit(node: ast.AST, prefix: str) -> None:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    n = child.end_lineno - child.lineno + 1
                    if n > limit:
                        out.append((f"{_short(name)}.{prefix}{child.name}", n))
                    visit(child, f"{prefix}{child.name}.")
                elif isinstance(child, ast.ClassDef):
                    visit(child, f"{prefix}{child.name}.")
                else:
                    visit(child, prefix)

        visit(ast.parse(path.read_text(), str(path)), "")
    return sorted(out)


def test_no_function_over_80_lines(graph):
    mods, _ = graph
    long = [f"{f}: {n} lines" for f, n in long_functions(mods) if f not in LONG_ALLOWED]
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines (split them by what they do):\n" + "\n".join(long)
    stale = sorted(set(LONG_ALLOWED) - {f for f, _ in long_functions(mods)})
    assert not stale, f"take these off LONG_ALLOWED (they fit in {MAX_FUNCTION_LINES} lines now): {stale}"


def test_self_check_finds_a_long_function(tmp_path):
    pkg = tmp_path / PACKAGE
    pkg.mkdir()
    body = "\n".join(f"        x{i} = {i}" for i in range(79))
    (pkg / "__init__.py").write_text("")
    (pkg / "long.py").write_text(f"class A:\n    def f(self):\n{body}\n\n    def g(self):\n{body}\n        x = 1\n")
    assert long_functions(modules(tmp_path)) == [("long.A.g", 81)]


# -- names a newcomer can follow -------------------------------------------------------------
#: File names that two folders of src/ share, each with why it may. The owner takes an entry
#: off when the branch named in it merges (issue 25 item 5).
SHARED_FILE_NAMES: dict[str, str] = {
    "__init__.py": "every package has one",
    "simgap.py": "evaluation/ (the sim-gap suite) and figures/ (its figure): the folder says which",
}


def shared_file_names(src: Path = SRC) -> dict[str, list[str]]:
    """File name -> its folders under the package, for names found in two folders or more."""
    seen: dict[str, list[str]] = {}
    for path in sorted((src / PACKAGE).rglob("*.py")):
        seen.setdefault(path.name, []).append(str(path.parent.relative_to(src / PACKAGE)))
    return {name: folders for name, folders in seen.items() if len(folders) > 1}


def test_no_two_files_share_a_name_unless_the_folders_tell_them_apart():
    shared = {n: f for n, f in shared_file_names().items() if n not in SHARED_FILE_NAMES}
    assert not shared, ("files with one name in two folders (rename one for what it holds, e.g. "
                        f"ros2/controller_node.py; or say why in SHARED_FILE_NAMES): {shared}")
    stale = sorted(set(SHARED_FILE_NAMES) - set(shared_file_names()))
    assert not stale, f"take these off SHARED_FILE_NAMES (only one file has the name now): {stale}"
