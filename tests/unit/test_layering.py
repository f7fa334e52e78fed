"""The library never depends on the CLI: no module outside commands/ and cli.py imports them."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[2] / "src" / "pillarflow"


def _imports(path: Path, root: Path = PKG) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    rel = path.relative_to(root).with_suffix("").parts
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # resolve a relative import against the module's package
                base = list(rel[:-1]) if path.name != "__init__.py" else list(rel[:-1])
                base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
                mod = ".".join(["pillarflow", *base, *([node.module] if node.module else [])])
            else:
                mod = node.module or ""
            out.append(mod)
            out += [f"{mod}.{a.name}" for a in node.names]
    return out


def test_no_library_module_imports_the_cli():
    bad = []
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG)
        if rel.parts[0] == "commands" or rel.name == "cli.py":
            continue
        for mod in _imports(path):
            if mod.startswith(("pillarflow.commands", "pillarflow.cli")):
                bad.append(f"{rel}: {mod}")
    assert not bad, bad


def test_the_check_sees_a_relative_import(tmp_path):
    # the resolver above on a module like reproduce/run.py importing ..commands._common
    src = tmp_path / "pillarflow" / "reproduce" / "probe.py"
    src.parent.mkdir(parents=True)
    src.write_text("from ..commands._common import print_json\nfrom . import plan\n")
    mods = _imports(src, tmp_path / "pillarflow")
    assert "pillarflow.commands._common" in mods and "pillarflow.reproduce" in mods
