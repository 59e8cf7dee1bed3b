"""The import graph matches docs/architecture.md: no module imports a higher layer, nothing imports the CLI."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "src" / "stewart_uq"


def _layers() -> dict[str, int]:
    """Module -> layer, read from the table of docs/architecture.md."""
    out: dict[str, int] = {}
    for line in (ROOT / "docs" / "architecture.md").read_text().splitlines():
        m = re.match(r"\| (\d+) \| (.+?) \|", line)
        if m:
            for name in re.findall(r"`([a-z_]+)`", m.group(2)):
                out[name] = int(m.group(1))
    return out


def _imports(path: Path, *, lazy_plots: bool = True) -> set[str]:
    """Package modules imported by a file (module and function level, relative or absolute).

    With ``lazy_plots``, ``plots`` imported inside a function is left out: a result's ``.plot()`` method
    delegating to the plotting module when called is the one allowed upward import.
    """
    rel = path.relative_to(PKG)
    depth = len(rel.parts) - 1  # 0 for stewart_uq/x.py, 1 for stewart_uq/cli/x.py
    tree = ast.parse(path.read_text())
    in_function = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                   for n in ast.walk(f)}
    found: set[str] = set()
    for node in ast.walk(tree):
        if lazy_plots and id(node) in in_function and isinstance(node, ast.ImportFrom) and \
                node.module in ("plots",) and node.level == 1:
            continue
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(rel.parts[:-1])[: max(0, depth - (node.level - 1))]
                mod = [*base, *(node.module.split(".") if node.module else [])]
                if not mod:  # from . import x, y
                    found |= {a.name for a in node.names}
                else:
                    found.add(mod[0])
            elif node.module and node.module.startswith("stewart_uq."):
                found.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            found |= {a.name.split(".")[1] for a in node.names if a.name.startswith("stewart_uq.")}
    return found


def test_every_module_is_in_the_layer_table() -> None:
    layers = _layers()
    modules = {p.stem for p in PKG.glob("*.py") if p.stem != "__init__"} | {"cli"}
    assert modules == set(layers), f"not in docs/architecture.md: {modules - set(layers)}; " \
                                   f"no such module: {set(layers) - modules}"


def test_imports_respect_the_layers() -> None:
    layers = _layers()
    bad = []
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG)
        if rel.name == "__init__.py" and len(rel.parts) == 1:
            continue  # the package's public namespace re-exports every layer
        me = rel.parts[0] if len(rel.parts) > 1 else rel.stem
        for dep in _imports(path) - {me, "__version__"}:
            if dep not in layers:
                continue
            if dep == "cli" or layers[dep] > layers[me]:
                bad.append(f"{rel} (layer {layers[me]}) imports {dep} (layer {layers[dep]})")
    assert not bad, "imports against docs/architecture.md:\n" + "\n".join(sorted(bad))
