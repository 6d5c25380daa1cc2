"""The package's layers (docs/architecture.md): every module imports only its own layer and those below it, and
no imports go round a circle. Every import counts, those inside functions too."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

#: bottom to top; a module's layer is its first package under medoe (the root package itself is the bottom)
LAYERS = ["", "core", "envs", "examples", "algos", "zoo", "train", "curriculum", "api", "render", "analysis",
          "studies", "cli", "__main__"]

def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports() -> dict[str, set[str]]:
    """Module -> the medoe modules it imports (a name imported from a package counts as its submodule when
    there is one)."""
    paths = {module_name(p): p for p in (SRC / "medoe").rglob("*.py")}
    graph = {}
    for name, path in paths.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    found.add(sub if sub in paths else target)
            elif isinstance(node, ast.Import):
                found.update(alias.name for alias in node.names)
        graph[name] = {m for m in found if m in paths and m != name}
    return graph


def layer(module: str) -> int:
    parts = module.split(".")
    return LAYERS.index(parts[1] if len(parts) > 1 else "")


def cycles(graph: dict[str, set[str]]) -> list[set[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(component)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_every_module_belongs_to_a_layer():
    unknown = sorted(m for m in imports() if (m.split(".") + [""])[1] not in LAYERS)
    assert not unknown, f"modules outside the layers of docs/architecture.md: {unknown}"


def test_no_import_goes_up_a_layer():
    graph = imports()
    upward = sorted(f"{a} imports {b}" for a, deps in graph.items() for b in deps if layer(b) > layer(a))
    assert not upward, "imports going up a layer:\n" + "\n".join(upward)


def test_no_import_goes_round_a_circle():
    found = cycles(imports())
    assert not found, "import cycles:\n" + "\n".join(" <-> ".join(sorted(c)) for c in found)


def test_the_checker_sees_function_level_and_relative_imports(tmp_path, monkeypatch):
    pkg = tmp_path / "medoe"
    (pkg / "core").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "core" / "__init__.py").write_text("")
    (pkg / "core" / "a.py").write_text("def f():\n    from ..cli import main\n")
    (pkg / "cli.py").write_text("from .core import a\n")
    monkeypatch.setattr(__import__(__name__), "SRC", tmp_path)
    graph = imports()
    assert graph["medoe.core.a"] == {"medoe.cli"} and graph["medoe.cli"] == {"medoe.core.a"}
    assert cycles(graph) == [{"medoe.core.a", "medoe.cli"}]
    assert layer("medoe.cli") > layer("medoe.core.a")


def test_the_old_module_names_are_the_modules_at_their_new_places():
    import importlib

    import medoe.train.runner
    old = importlib.import_module("medoe.runner")
    assert old is medoe.train.runner
    from medoe.config import ConfigError
    from medoe.core.config import ConfigError as moved
    assert ConfigError is moved
