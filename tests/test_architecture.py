"""The layering of the repository (docs/architecture.md): no cycles, no upward imports."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("import_graph", ROOT / "scripts/import_graph.py")
ig = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ig)


def test_every_module_has_a_layer():
    assert ig.unlayered(ig.graph()) == []


def test_no_import_cycles():
    assert ig.cycles(ig.graph()) == []


def test_no_import_from_a_lower_layer_to_a_higher_one():
    assert ig.upward(ig.graph()) == []


def test_the_graph_sees_relative_function_level_and_from_imports(tmp_path, monkeypatch):
    """The analysis itself: a tiny package whose modules import each other in every form."""
    pkg = tmp_path / "simworld"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from simworld.sub import b\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "b.py").write_text("def f():\n    from ..a import x\n")
    (pkg / "c.py").write_text("import simworld.sub.b as bb\n")
    (tmp_path / "cross").mkdir()
    monkeypatch.setattr(ig, "ROOT", tmp_path)
    g = ig.graph()
    assert g["simworld.a"] == {"simworld.sub.b": (1, False)}
    assert g["simworld.sub.b"] == {"simworld.a": (2, True)}
    assert g["simworld.c"] == {"simworld.sub.b": (1, False)}
    assert ig.cycles(g) == [["simworld.a", "simworld.sub.b"]]
    monkeypatch.setattr(ig, "LAYERS", [("low", ("simworld.sub",)), ("high", ("simworld",))])
    assert ig.upward(g) == [("simworld.sub.b", "simworld.a", 2)]


def test_architecture_doc_lists_every_module():
    """docs/architecture.md has one line per module (and none for a module that is gone)."""
    doc = (ROOT / "docs" / "architecture.md").read_text()
    files = {str(p.relative_to(ROOT)) for p in ig.modules().values() if p.name != "__init__.py"}
    listed = set(re.findall(r"^- `((?:simworld|cross)/[^`]+\.py)`", doc, flags=re.M))
    assert files - listed == set(), "undocumented modules"
    assert listed - files == set(), "documented modules that do not exist"
