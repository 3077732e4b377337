"""The package's layers (ARCHITECTURE.md): import-linter's contracts in pyproject.toml, and no
import circle anywhere (grimp's import graph, which import-linter is built on)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

grimp = pytest.importorskip("grimp", reason="import-linter (the test extra) is not installed")


def test_the_import_linter_contracts_are_kept(capsys):
    from importlinter.cli import lint_imports

    sys.path.insert(0, str(ROOT))
    try:
        code = lint_imports(config_filename=str(ROOT / "pyproject.toml"))
    finally:
        sys.path.remove(str(ROOT))
    out = capsys.readouterr().out
    assert code == 0, out
    assert "4 kept, 0 broken" in out, out


def _cycles(graph) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = 0
    for root in sorted(graph.modules):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.find_modules_directly_imported_by(root))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph.find_modules_directly_imported_by(w)))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def test_no_module_imports_itself_through_others():
    graph = grimp.build_graph("drake_fold", include_external_packages=False)
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    # a second check of the finder itself on a hand-made graph: a → b → c → a, c → d
    class Graph:
        modules = {"a", "b", "c", "d"}
        edges = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set()}

        def find_modules_directly_imported_by(self, m):
            return self.edges[m]

    assert _cycles(Graph()) == [["a", "b", "c"]]


def test_port_names_are_written_only_in_ports_py():
    import re

    from drake_fold import ports

    assert len(ports.ALL_PORT_NAMES) == len(set(ports.ALL_PORT_NAMES)) >= 30
    hits = []
    for path in (ROOT / "drake_fold").rglob("*.py"):
        if path == ROOT / "drake_fold" / "ports.py":
            continue
        text = path.read_text()
        for name in ports.ALL_PORT_NAMES:
            if re.search(r"([\"'])" + re.escape(name) + r"\1", text):
                hits.append(f"{path.relative_to(ROOT)}: {name}")
    assert hits == []
