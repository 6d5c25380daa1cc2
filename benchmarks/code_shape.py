"""How the package's code is shaped: string-key subscripts per package, and its largest pieces.

    python benchmarks/code_shape.py [SRC]        # default src/medoe

A *string-key subscript* is an ``ast.Subscript`` whose slice is a ``str`` constant
(``row["return"]``, ``state["params"]``): a field read by name from a dict where a
typed record would name it as an attribute. The counts are per top-level package
(``algos``, ``train``, ...; a top-level module such as ``zoo.py`` counts on its own),
then the issue-46 group (algos + train + zoo.py) and the whole package.

The largest module is counted in lines, the largest class and function in lines
from their ``def``/``class`` line to their last line (decorators excluded).
"""

from __future__ import annotations

import ast
import sys
from collections import Counter
from pathlib import Path


def string_key_subscripts(tree: ast.AST) -> int:
    return sum(
        1
        for node in ast.walk(tree)
        if isinstance(node, ast.Subscript)
        and isinstance(node.slice, ast.Constant)
        and isinstance(node.slice.value, str)
    )


def package_of(path: Path, root: Path) -> str:
    parts = path.relative_to(root).parts
    return parts[0] if len(parts) > 1 else parts[0]


def main(argv: list[str]) -> None:
    root = Path(argv[0] if argv else "src/medoe")
    counts: Counter[str] = Counter()
    modules, classes, functions = [], [], []
    for path in sorted(root.rglob("*.py")):
        source = path.read_text()
        tree = ast.parse(source)
        counts[package_of(path, root)] += string_key_subscripts(tree)
        name = str(path.relative_to(root.parent))
        modules.append((len(source.splitlines()), name))
        for node in ast.walk(tree):
            size = (node.end_lineno or node.lineno) - node.lineno + 1 if hasattr(node, "lineno") else 0
            if isinstance(node, ast.ClassDef):
                classes.append((size, f"{name}:{node.lineno} {node.name}"))
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                functions.append((size, f"{name}:{node.lineno} {node.name}"))
    print("string-key subscripts (ast.Subscript with a str-constant slice), per package:")
    for package, count in sorted(counts.items(), key=lambda item: (-item[1], item[0])):
        print(f"  {package:<16} {count:>4}")
    group = counts["algos"] + counts["train"] + counts["zoo.py"]
    print(f"  {'algos+train+zoo':<16} {group:>4}")
    print(f"  {'package':<16} {sum(counts.values()):>4}")
    for label, items in (("module", modules), ("class", classes), ("function", functions)):
        items.sort(reverse=True)
        top = ", ".join(f"{where} ({size} lines)" for size, where in items[:3])
        print(f"largest {label}s: {top}")


if __name__ == "__main__":
    main(sys.argv[1:])
