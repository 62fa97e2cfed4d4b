"""The package's layering (README, "Development"): a module imports only from its own layer
or lower ones, and the FMU slave sources import nothing of railtrack. Inside the command
line package ``railtrack/cli/`` (the top layer, one module per command group) there is no
import circle and no module imports another's private (underscore) names; no module of the
package, and no Python source of the FMUs (``fmu_src/*.py``), passes the size limit.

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
TOP = {"study", "plots", "plots_bogie", "plots_discrete", "plots_rolling", "cli", "__init__"}
MAX_LINES = 700
"""Size limit of a module (lines; the rule is "past ~600 lines split along seams")."""
OVER_THE_LIMIT = set()
"""Modules still past :data:`MAX_LINES`, each with its split under way (issue 22)."""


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


def _import_froms(path, dotted):
    """``(target, names)`` of every ``from ... import`` of railtrack in the file (lazy too)."""
    package = dotted.split(".") if path.name == "__init__.py" else dotted.split(".")[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[:len(package) - (node.level - 1)]
            yield ".".join(base + (node.module.split(".") if node.module else [])), \
                [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "railtrack":
            yield ".".join(node.module.split(".")[1:]), [a.name for a in node.names]


CLI = [(p, d) for p, d in modules() if d == "cli" or d.startswith("cli.")]


def test_the_cli_is_a_package_of_command_groups():
    names = {d for _, d in CLI}
    assert {"cli", "cli.parser", "cli.physics", "cli.fit", "cli.timedomain", "cli.study",
            "cli.build", "cli.output", "cli.checks"} <= names, names
    assert not list(PKG.glob("cli_*.py")), "the command line lives in railtrack/cli/"


@pytest.mark.parametrize("path,dotted", list(modules()), ids=lambda x: str(x))
def test_the_cli_is_the_top_layer(path, dotted):
    """Nothing of the library imports the command line (study, plots sit beside it)."""
    if dotted == "cli" or dotted.startswith("cli."):
        return
    cli = [t for t in imports_of(path, dotted) if t == "cli" or t.startswith("cli.")]
    assert not cli, f"railtrack.{dotted} imports the command line: {cli}"


@pytest.mark.parametrize("path,dotted", CLI, ids=lambda x: str(x))
def test_no_cli_module_imports_a_private_name_of_another(path, dotted):
    private = [f"{target}.{n}" for target, names in _import_froms(path, dotted)
               for n in names if n.startswith("_") and not n.startswith("__")]
    assert not private, f"railtrack.{dotted} imports private names: {private}"


def test_the_cli_modules_import_no_circle():
    graph = {d: {t for t in imports_of(p, d) if t in dict(map(reversed, CLI))}
             for p, d in CLI}
    done, stack = set(), []

    def visit(node):
        if node in stack:
            raise AssertionError("import circle: " + " -> ".join(
                stack[stack.index(node):] + [node]))
        if node in done:
            return
        stack.append(node)
        for t in sorted(graph[node]):
            visit(t)
        stack.pop()
        done.add(node)

    for node in sorted(graph):
        visit(node)


@pytest.mark.parametrize("path,dotted", list(modules()), ids=lambda x: str(x))
def test_a_module_is_within_the_size_limit(path, dotted):
    rel = path.relative_to(PKG).as_posix()
    n = len(path.read_text().splitlines())
    if rel in OVER_THE_LIMIT:
        pytest.skip(f"{rel}: {n} lines, being split")
    assert n <= MAX_LINES, f"railtrack/{rel} has {n} lines, more than {MAX_LINES}: split it"


@pytest.mark.parametrize("path", sorted(p for p in (ROOT / "fmu_src").rglob("*")
                                        if p.suffix in (".c", ".h", ".py")),
                         ids=lambda p: p.relative_to(ROOT).as_posix())
def test_an_fmu_source_is_within_the_size_limit(path):
    """The FMUs' sources (C and the PythonFMU slave) keep the modules' limit too
    (railtrack_model.c had grown to 1348 lines and railtrack_fmu.py to 1108 before their
    splits)."""
    n = len(path.read_text().splitlines())
    assert n <= MAX_LINES, (f"{path.relative_to(ROOT).as_posix()} has {n} lines, more than "
                            f"{MAX_LINES}: split it")
