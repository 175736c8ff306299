"""The package's layers (docs/architecture.md): no import runs from a lower layer to a higher one,
plants, controllers and estimators never import each other, only ``viz`` imports matplotlib,
and the test oracles in ``twosr_mpc.testing`` are never imported at run time.

Checked twice: statically, on every import statement of the package (those inside functions
too), and at run time, by importing a room in a fresh interpreter and listing what it loaded.
"""

from __future__ import annotations

import ast
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "twosr_mpc"

#: Layers from the bottom up; a module may import its own layer and those below it.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("twosr_mpc.errors", "twosr_mpc.fileio"),
    ("twosr_mpc.config.params", "twosr_mpc.config.data", "twosr_mpc"),
    ("twosr_mpc.model",),
    ("twosr_mpc.config",),  # tasks and suites: a task is checked against the model's geometry
    ("twosr_mpc.loop.interfaces", "twosr_mpc.loop.result", "twosr_mpc.loop.watchdog",
     "twosr_mpc.loop.worker"),
    ("twosr_mpc.plants", "twosr_mpc.controllers", "twosr_mpc.estimators"),
    ("twosr_mpc.loop.simulator", "twosr_mpc.loop"),
    ("twosr_mpc.analysis",),
    ("twosr_mpc.simulate",),
    ("twosr_mpc.viz",),
    ("twosr_mpc.cli",),
    ("twosr_mpc.testing",),
)

#: Rooms of one layer that must not import each other.
PEERS = ("twosr_mpc.plants", "twosr_mpc.controllers", "twosr_mpc.estimators")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _owner(name: str, table: tuple[str, ...]) -> str | None:
    """The longest entry of table that is name or a package above it."""
    best = None
    for prefix in table:
        if (name == prefix or name.startswith(prefix + ".")) and (
                best is None or len(prefix) > len(best)):
            best = prefix
    return best


def _layer(name: str) -> int:
    flat = tuple(p for layer in LAYERS for p in layer)
    owner = _owner(name, flat)
    assert owner is not None, f"{name} is in no layer: add it to LAYERS"
    return next(i for i, layer in enumerate(LAYERS) if owner in layer)


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:
        return False


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, imported module) of every import in a file; ``from twosr_mpc import x`` names the
    submodule x when there is one, else the package."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            assert node.level == 0, f"{path}:{node.lineno}: relative import"
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                is_sub = full.startswith("twosr_mpc") and _is_module(full)
                out.append((node.lineno, full if is_sub else node.module))
    return out


MODULES = sorted(PACKAGE.rglob("*.py"))
IMPORTS = {_module_name(p): (p, _imports(p)) for p in MODULES}


def test_every_module_has_a_layer():
    for name in IMPORTS:
        _layer(name)


def _violations(name: str, imports: list[tuple[int, str]]) -> list[str]:
    """Why each import of module ``name`` breaks the layers (empty when none does)."""
    mine = _layer(name)
    room = _owner(name, PEERS)
    out = []
    for line, target in imports:
        if not target.startswith("twosr_mpc"):
            continue
        where = f"line {line} imports {target}"
        if _layer(target) > mine:
            out.append(f"{where}, a higher layer")
        other = _owner(target, PEERS)
        if room is not None and other is not None and other != room:
            out.append(f"{where}, a peer room")
        if not name.startswith("twosr_mpc.testing") and target.startswith("twosr_mpc.testing"):
            out.append(f"{where}, a test oracle")
    return out


@pytest.mark.parametrize("name", sorted(IMPORTS))
def test_no_import_runs_upwards(name):
    path, imports = IMPORTS[name]
    assert _violations(name, imports) == [], str(path.relative_to(PACKAGE.parent))


def test_only_viz_imports_matplotlib():
    for name, (path, imports) in IMPORTS.items():
        if name.startswith("twosr_mpc.viz"):
            continue
        bad = [line for line, target in imports if target.split(".")[0] == "matplotlib"]
        assert not bad, f"{path.relative_to(PACKAGE.parent)}:{bad[0]} imports matplotlib"


def test_the_layers_checker_sees_a_violation(tmp_path):
    """The checker itself fails on each kind of bad import (so the tests above can fail)."""
    bad = tmp_path / "bad.py"
    bad.write_text("from twosr_mpc.controllers.greedy import GreedyPlanner\n"
                   "import twosr_mpc.testing.reference\n"
                   "from twosr_mpc.plants import make_plant\n")
    imports = _imports(bad)
    assert imports == [(1, "twosr_mpc.controllers.greedy"), (2, "twosr_mpc.testing.reference"),
                       (3, "twosr_mpc.plants")]
    assert _violations("twosr_mpc.plants.thermal", imports[:1]) == [
        "line 1 imports twosr_mpc.controllers.greedy, a peer room"]
    assert _violations("twosr_mpc.model.kinematics", imports) == [
        "line 1 imports twosr_mpc.controllers.greedy, a higher layer",
        "line 2 imports twosr_mpc.testing.reference, a higher layer",
        "line 2 imports twosr_mpc.testing.reference, a test oracle",
        "line 3 imports twosr_mpc.plants, a higher layer"]
    assert _violations("twosr_mpc.cli", imports[2:]) == []


def _loaded_after(module: str) -> list[str]:
    code = (f"import json, sys; import {module}; "
            "print(json.dumps(sorted(m for m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    return json.loads(out)


@pytest.mark.parametrize(("module", "absent"), [
    ("twosr_mpc.plants", ("twosr_mpc.controllers", "twosr_mpc.estimators", "matplotlib")),
    ("twosr_mpc.controllers", ("twosr_mpc.plants", "twosr_mpc.estimators", "matplotlib")),
    ("twosr_mpc.loop.simulator", ("twosr_mpc.plants", "twosr_mpc.controllers", "matplotlib")),
    ("twosr_mpc.cli", ("matplotlib", "twosr_mpc.testing", "twosr_mpc.viz")),
    ("twosr_mpc", ("casadi", "twosr_mpc.model")),
])
@pytest.mark.closed_loop
def test_importing_a_room_loads_only_what_it_needs(module, absent):
    loaded = _loaded_after(module)
    for name in absent:
        hit = [m for m in loaded if m == name or m.startswith(name + ".")]
        assert not hit, f"importing {module} loads {hit[0]}"
