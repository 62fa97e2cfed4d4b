"""The package's layering (README, "Development"): a module imports only from its own layer
or lower ones, and the FMU slave sources import nothing of railtrack.

Read from the source text (ast), so a lazy import inside a function counts as well.
"""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "railtrack"
# lowest first; the shared utilities sit below everything, the user-facing modules on top
UTILITIES = {"errors", "units", "outputs", "resources", "extras"}
LAYERS = ["track", "frequency", "statespace", "fmu", "timedomain"]
TOP = {"study", "plots", "plots_bogie", "plots_discrete", "cli", "cli_wheels", "cli_discrete",
       "cli_spectra", "cli_checks", "cli_rolling", "cli_loads", "__init__"}


def layer_of(dotted):
    """Rank of a module given as its dotted path below railtrack ('track.beam', 'errors')."""
    head = dotted.split(".")[0]
    if head in UTILITIES:
        return 0
    if head in LAYERS:
        return 1 + LAYERS.index(head)
    if head in TOP:
        return 1 + len(LAYERS)
    raise AssertionError(f"module railtrack.{dotted} is in no layer of tests/test_layout.py")


def modules():
    for p in sorted(PKG.rglob("*.py")):
        rel = p.relative_to(PKG).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" and len(rel.parts) > 1 else rel.parts
        yield p, ".".join(parts)


def _is_module(parts):
    p = PKG.joinpath(*parts)
    return p.with_suffix(".py").exists() or (p / "__init__.py").exists()


def imports_of(path, dotted):
    """Dotted targets (below railtrack) of every railtrack import in the file."""
    package = dotted.split(".")[:-1] if path.name != "__init__.py" else dotted.split(".")
    if path.name == "__init__.py" and path.parent == PKG:
        package = []
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                target = base + (node.module.split(".") if node.module else [])
                if node.module is None:  # from . import x: a module, or a name of __init__
                    out += [".".join(target + [a.name]) if _is_module(target + [a.name])
                            else ".".join(target) or "__init__" for a in node.names]
                    continue
                out.append(".".join(target) or "__init__")
            elif node.module and node.module.split(".")[0] == "railtrack":
                out.append(".".join(node.module.split(".")[1:]) or "__init__")
        elif isinstance(node, ast.Import):
            out += [".".join(a.name.split(".")[1:]) or "__init__" for a in node.names
                    if a.name.split(".")[0] == "railtrack"]
    return out


@pytest.mark.parametrize("path,dotted", list(modules()), ids=lambda x: str(x))
def test_a_module_imports_only_its_layer_or_lower(path, dotted):
    own = layer_of(dotted)
    upward = [t for t in imports_of(path, dotted) if t != "__init__" and layer_of(t) > own]
    assert not upward, f"railtrack.{dotted} (layer {own}) imports upper layers: {upward}"


def test_the_fmu_sources_import_nothing_of_railtrack():
    for p in (ROOT / "fmu_src").glob("*.py"):
        tree = ast.parse(p.read_text())
        names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
        assert not [n for n in names if n.split(".")[0] == "railtrack"], p
