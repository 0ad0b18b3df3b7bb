"""The package's layering, read from its import graph (every import statement, those
inside functions included): core <- linalg <- engine <- analysis <- pipeline <- bench <-
the command line. A module may import its own layer and those below, never above, and
no chain of imports may lead back to where it started."""
from pathlib import Path

from jamflow.core.sources import package_imports

SRC = Path(__file__).resolve().parents[1] / "src" / "jamflow"
LAYERS = ["core", "linalg", "engine", "analysis", "pipeline", "bench"]


def layer(rel: str) -> int:
    """0 for the package root's own helpers, 1.. for the subpackages, last for the command line."""
    top = rel.split("/")[0]
    if top in ("cli.py", "__main__.py"):
        return len(LAYERS) + 1
    return LAYERS.index(top) + 1 if top in LAYERS else 0


def graph() -> dict[str, set[str]]:
    """module path -> the module paths it imports (package __init__ files left out: each
    is imported on the way to its modules and imports nothing of them)."""
    modules = [p.relative_to(SRC).as_posix() for p in SRC.rglob("*.py") if "__pycache__" not in p.parts]
    return {m: {d for d in package_imports(m, SRC) if not d.endswith("__init__.py") and d != m}
            for m in modules if not m.endswith("__init__.py")}


def test_no_import_reaches_a_higher_layer():
    up = sorted(f"{a} -> {b}" for a, deps in graph().items() for b in deps if layer(b) > layer(a))
    assert not up, "imports from a lower layer to a higher one: " + "; ".join(up)


def test_no_import_cycle():
    g = graph()
    state, cycles = {}, []

    def visit(node, path):
        state[node] = "open"
        for dep in sorted(g.get(node, ())):
            if state.get(dep) == "open":
                cycles.append(" -> ".join(path[path.index(dep):] + [dep]))
            elif dep not in state:
                visit(dep, path + [dep])
        state[node] = "done"

    for node in sorted(g):
        if node not in state:
            visit(node, [node])
    assert not cycles, "import cycles: " + "; ".join(cycles)


def test_each_subpackage_names_its_public_api():
    import importlib

    for name in LAYERS:
        package = importlib.import_module(f"jamflow.{name}")
        assert package.__all__, name
        for public in package.__all__:
            assert getattr(package, public) is not None, f"jamflow.{name}.{public}"


def test_the_layers_are_what_the_modules_import():
    # the graph between layers as it stands (printed by -s): every subpackage is used
    g = graph()
    used = {(layer(a), layer(b)) for a, deps in g.items() for b in deps if layer(a) != layer(b)}
    names = ["(root)"] + LAYERS + ["cli"]
    for k in range(1, len(LAYERS) + 2):
        below = sorted({names[b] for a, b in used if a == k})
        print(f"{names[k]} imports {', '.join(below) or 'nothing of jamflow'}")
    assert {b for _, b in used} >= set(range(1, len(LAYERS) + 1)) - {len(LAYERS)}
