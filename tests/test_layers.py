"""The package's layers (docs/architecture.md): every module imports only its own layer and those below it, and
no imports go round a circle. Every import counts, those inside functions too."""

import ast
import re
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
DOC = Path(__file__).resolve().parents[1] / "docs" / "architecture.md"


def doc_layers() -> dict[str, int]:
    """The layer of each package, read from docs/architecture.md's table (``| N | `pkg/` | ...``), so that the
    test and the documentation cannot disagree; the root package is ``""``, ``python -m medoe`` sits with cli."""
    out = {}
    for line in DOC.read_text().splitlines():
        m = re.match(r"\|\s*(\d+)\s*\|\s*`([^`]+)`", line)
        if m:
            name = m.group(2).rstrip("/")
            out["" if name == "medoe" else name] = int(m.group(1))
    out["__main__"] = out["cli"]
    return out


LAYERS = doc_layers()

#: the one import that goes up, by design: the root package's lazy ``medoe.load_run`` / ``medoe.load_team``
#: (its ``__getattr__``), the front door of the Python API
FRONT_DOOR = {("medoe", "medoe.api")}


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
            elif isinstance(node, ast.Call) and node.args and _is_import_module(node.func):
                target = _static_module(node.args[0], name)
                if target:
                    found.add(target)
        graph[name] = {m for m in found if m in paths and m != name}
    return graph


def _is_import_module(func) -> bool:
    return (isinstance(func, ast.Attribute) and func.attr == "import_module") or \
        (isinstance(func, ast.Name) and func.id == "import_module")


def _static_module(arg, module: str) -> str | None:
    """The module an ``import_module(...)`` names where it is known before running: a string, or an f-string
    that starts with ``{__name__}`` (this module's own name) and goes on with text; a part computed at run
    time ends the name there."""
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        return arg.value
    if not isinstance(arg, ast.JoinedStr):
        return None
    name = ""
    for i, part in enumerate(arg.values):
        if i == 0 and isinstance(part, ast.FormattedValue) and isinstance(part.value, ast.Name) \
                and part.value.id == "__name__":
            name = module
        elif isinstance(part, ast.Constant):
            name += part.value
        else:
            break
    return name.rstrip(".") or None


def layer(module: str) -> int:
    parts = module.split(".")
    return LAYERS[parts[1] if len(parts) > 1 else ""]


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
    assert LAYERS[""] == 0 and LAYERS["core"] == 1 and LAYERS["cli"] > LAYERS["studies"] > LAYERS["analysis"]
    assert not unknown, f"modules outside the layers of docs/architecture.md: {unknown}"


def test_no_import_goes_up_a_layer():
    graph = imports()
    upward = sorted(f"{a} imports {b}" for a, deps in graph.items() for b in deps
                    if layer(b) > layer(a) and (a, b) not in FRONT_DOOR)
    assert not upward, "imports going up a layer:\n" + "\n".join(upward)


def test_no_import_goes_round_a_circle():
    graph = {a: {b for b in deps if (a, b) not in FRONT_DOOR} for a, deps in imports().items()}   # lazy, by name
    found = cycles(graph)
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


def test_the_checker_sees_import_module_by_name(tmp_path, monkeypatch):
    # importlib.import_module("medoe....") and import_module(f"{__name__}.x") count as imports
    pkg = tmp_path / "medoe"
    (pkg / "core").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "core" / "__init__.py").write_text("import importlib\n\ndef f():\n    return importlib.import_module("
                                             "f'{__name__}.b')\n")
    (pkg / "core" / "b.py").write_text("from importlib import import_module\nimport_module('medoe.cli')\n")
    (pkg / "cli.py").write_text("")
    monkeypatch.setattr(__import__(__name__), "SRC", tmp_path)
    graph = imports()
    assert graph["medoe.core"] == {"medoe.core.b"} and graph["medoe.core.b"] == {"medoe.cli"}


def test_the_old_module_names_are_gone():
    import importlib

    import pytest
    for old in ("medoe.runner", "medoe.config", "medoe.train.runner", "medoe.analysis.paper"):
        with pytest.raises(ModuleNotFoundError):
            importlib.import_module(old)
