"""The layout docs/design.md §4 promises: import layers, short modules, citations that resolve."""

import ast
import pathlib
import re

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
PKG = REPO / "src" / "regrasp"

#: docs/design.md §4: a package may import its own layer and the layers below (one entry per
#: package or top-level module).
LAYERS = {
    0: {"constants", "errors", "__init__"},
    1: {"kernels"},
    2: {"grasp", "geometry"},
    3: {"discrete", "continuous"},
    4: {"pipeline"},
    5: {"report", "datasets"},
    6: {"cli"},
}
#: Basenames that several modules may share: the same role in parallel packages (a graph, its
#: edges and its plans, discrete and continuous; a kernel beside the module it serves; a
#: pipeline stage named after what it runs; a package's __init__).
SHARED_BASENAMES = {"__init__", "closure", "cones", "edges", "friction", "graph", "load", "lp",
                    "pieces", "plans", "sample", "search", "slides"}
LAYER = {name: level for level, names in LAYERS.items() for name in names}
#: the longest a source file may be (a screen or two of scrolling to find its concept)
MAX_LINES = 500


def _modules():
    return sorted(p for p in PKG.rglob("*.py") if "__pycache__" not in p.parts)


def _top(path):
    """The top-level unit of a source file: ``kernels``, ``mesh``, ``closure`` ..."""
    rel = path.relative_to(PKG).with_suffix("")
    return rel.parts[0]


def _imports(path):
    """The regrasp units a file imports (relative imports resolved)."""
    tree = ast.parse(path.read_text())
    rel = path.relative_to(PKG)
    package = list(rel.parts[:-1])  # the package the file is in, below regrasp
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)] if node.level > 1 else package
                parts = base + (node.module.split(".") if node.module else [])
                if parts:
                    out.add(parts[0])
                else:  # from . import x (at the top of regrasp)
                    out.update(a.name for a in node.names)
            elif node.module and node.module.split(".")[0] == "regrasp":
                parts = node.module.split(".")[1:]
                out.update([parts[0]] if parts else [a.name for a in node.names])
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "regrasp" and len(parts) > 1:
                    out.add(parts[1])
    return out - {"__version__"}


def test_every_module_is_in_a_layer():
    tops = {_top(p) for p in _modules()}
    assert tops <= set(LAYER), tops - set(LAYER)


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_imports_go_down_the_layers(path):
    me = _top(path)
    for other in _imports(path):
        assert other in LAYER, (path, other)
        assert LAYER[other] <= LAYER[me], f"{me} (layer {LAYER[me]}) imports {other}"
    if me == "kernels":
        assert _imports(path) <= {"kernels", "constants"}, _imports(path)


def test_no_two_modules_share_a_basename_but_parallel_ones():
    seen = {}
    for path in _modules():
        seen.setdefault(path.stem, []).append(str(path.relative_to(PKG)))
    twice = {k: v for k, v in seen.items() if len(v) > 1 and k not in SHARED_BASENAMES}
    assert not twice, twice


def test_tests_mirror_the_packages():
    """A test file below ``tests/<a>/<b>/`` tests the package ``regrasp.a.b``; the files at
    the top of ``tests/`` test the workflow, the CLI and the layout."""
    for path in (REPO / "tests").rglob("test_*.py"):
        rel = path.relative_to(REPO / "tests").parent
        if rel.parts:
            assert (PKG / rel / "__init__.py").exists(), f"{path}: no package regrasp.{rel}"


def test_stages_do_not_import_each_other():
    for path in (PKG / "pipeline" / "stages").glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                assert node.module is None or node.module == "", (path, node.module)
                assert not node.names or path.name == "__init__.py", path


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PKG)))
def test_source_files_are_short(path):
    n = len(path.read_text().splitlines())
    assert n <= MAX_LINES, f"{path.relative_to(REPO)} has {n} lines"


def _cited_files():
    roots = [REPO / "src", REPO / "tests", REPO / "workflow", REPO / "benchmarks", REPO / "data"]
    files = [REPO / "README.md", REPO / "Snakefile", REPO / "config.yaml"]
    for root in roots:
        files += [p for p in root.rglob("*") if p.suffix in (".py", ".smk", ".md", ".yaml",
                                                              ".rst") and p.is_file()
                  and "__pycache__" not in p.parts and "egg-info" not in str(p)]
    return files


def test_every_design_citation_resolves():
    design = (REPO / "docs" / "design.md").read_text()
    sections = {int(n) for n in re.findall(r"^## (\d+)\. ", design, re.M)}
    assert sections == set(range(1, 10))
    cited = 0
    for path in _cited_files():
        text = path.read_text(errors="replace")
        assert "DESIGN" + ".md" not in text, f"{path}: cites a design file the project lacks"
        for m in re.finditer(r"docs/design\.md((?:\s*(?:§|,|and)\s*\d+)+)", text):
            for n in re.findall(r"\d+", m.group(1)):
                assert int(n) in sections, f"{path}: docs/design.md §{n}"
                cited += 1
    assert cited >= 10
