"""The package's import structure: no cycles, no function-level imports, layers import downwards only, and a
cheap ``import selfcal``.

The graph is read from the source with :mod:`ast` (nothing is imported): every ``import`` and ``from ...
import`` of a ``selfcal`` module, at module level or inside a function, relative ones resolved. Importing
``selfcal.a.b`` also runs the package ``selfcal.a``'s ``__init__``, so such an edge counts for ``selfcal.a``
too (except for the importer's own packages, which are always initialised first).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import selfcal
from selfcal import records

SRC = Path(__file__).resolve().parents[1] / "src"
ROOT = SRC / "selfcal"

#: The layers, lowest first. A module may import its own component and any component of a lower layer; a
#: component is a top-level module or subpackage of ``selfcal`` (``selfcal.twoview.fundamental`` belongs to
#: ``twoview``). Same-layer imports are allowed where acyclic (twoview's examples use simulate's scenes, ...).
LAYERS: dict[int, tuple[str, ...]] = {
    # leaves: validation, codes and records every stage shares, the camera, linear algebra, the policy
    0: ("_validate", "_version", "reasons", "errors", "camera", "linalg", "lens", "records", "determinacy"),
    # the simulator and the generic solvers; simulate imports no estimator (it generates their data)
    1: ("simulate", "polysolve", "twoview", "distortion"),
    # estimators of K from two-view geometry
    2: ("kruppa", "rotating"),
    # motion and refinement on top of Kruppa
    3: ("motion",),
    # outputs read records, never the pipeline
    4: ("io", "report"),
    # images in, method chosen, result out
    5: ("pipeline",),
    # many sequences on dask, each a calibration
    6: ("batch",),
    # programs
    7: ("demo", "cli", "__main__"),
}
# The package ``__init__`` (``selfcal``) imports the leaves only (the camera, the errors, the version) and loads
# the rest on first use by ``importlib.import_module`` in its module-level ``__getattr__``, which is no import
# statement: it is outside the graph. Every other module has it initialised before it runs (an ancestor).
LAYER = {component: level for level, components in LAYERS.items() for component in components}


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES: dict[str, Path] = {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _resolve(importer: str, node: ast.ImportFrom | ast.Import) -> list[str]:
    """The selfcal modules an import statement loads (the deepest module each imported name is, or is in)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name == "selfcal" or a.name.startswith("selfcal.")]
    if node.level:
        package = importer if _is_package(importer) else importer.rpartition(".")[0]
        for _ in range(node.level - 1):
            package = package.rpartition(".")[0]
        base = f"{package}.{node.module}" if node.module else package
    else:
        base = node.module or ""
    if base != "selfcal" and not base.startswith("selfcal."):
        return []
    # ``from pkg import name``: ``pkg.name`` when it is a module, else ``pkg`` itself.
    return [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]


def _with_packages(importer: str, target: str) -> set[str]:
    """``target`` and the packages whose ``__init__`` importing it runs (not the importer's own packages)."""
    parts = target.split(".")
    own = {".".join(importer.split(".")[:k]) for k in range(1, importer.count(".") + 2)}
    out = {".".join(parts[:k]) for k in range(1, len(parts) + 1)} - own
    return {m for m in out if m in MODULES and m != importer}


def _imports(name: str) -> list[tuple[str, int, bool, str]]:
    """``(target, line, inside_a_function, function name)`` of every selfcal import in module ``name``."""
    tree = ast.parse(MODULES[name].read_text(encoding="utf-8"), filename=str(MODULES[name]))
    found = []

    def visit(node, function):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                visit(child, getattr(child, "name", "<lambda>"))
                continue
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                for target in _resolve(name, child):
                    found.append((target, child.lineno, function is not None, function or ""))
            visit(child, function)

    visit(tree, None)
    return found


IMPORTS = {name: _imports(name) for name in MODULES}
GRAPH = {
    name: {dep for target, *_ in found for dep in _with_packages(name, target)}
    for name, found in IMPORTS.items()
}


def _component(name: str) -> str:
    return name.split(".")[1] if name != "selfcal" else ""


def _cycles() -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []
    counter = [0]

    def strongconnect(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(GRAPH[v]):
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                scc.append(w)
                if w == v:
                    break
            if len(scc) > 1:
                out.append(sorted(scc))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(GRAPH)))
    for v in sorted(GRAPH):
        if v not in index:
            strongconnect(v)
    return out


def test_the_graph_is_read():
    """The parser sees the package: known edges are found, relative ones resolved."""
    assert len(MODULES) > 50
    assert "selfcal.camera" in GRAPH["selfcal.records"]
    assert "selfcal.simulate.luong_faugeras" in GRAPH["selfcal.simulate.radial"]
    assert "selfcal.simulate" in GRAPH["selfcal.demo"]  # through ``from .simulate import ...``


def test_every_component_has_a_layer():
    components = {_component(name) for name in MODULES} - {""}
    assert components == set(LAYER), f"unlisted: {components - set(LAYER)}, gone: {set(LAYER) - components}"


def test_no_import_cycles():
    cycles = _cycles()
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_no_function_level_imports_of_selfcal():
    inside = [
        f"{name}:{line} ({function}) imports {target}"
        for name, found in IMPORTS.items()
        for target, line, in_function, function in found
        if in_function
    ]
    assert not inside, "function-level imports of selfcal modules:\n" + "\n".join(sorted(inside))


def test_layers_import_downwards_only():
    upward = sorted(
        f"{name} (layer {LAYER[_component(name)]}) imports {dep} (layer {LAYER[_component(dep)]})"
        for name, deps in GRAPH.items()
        if name != "selfcal"
        for dep in deps
        if LAYER[_component(dep)] > LAYER[_component(name)]
    )
    assert not upward, "imports against the layers:\n" + "\n".join(upward)


@pytest.mark.parametrize(
    "component, forbidden",
    [
        # The simulator generates the estimators' data: it imports none of them (only the leaves).
        ("simulate", {c for c, level in LAYER.items() if level > 0}),
        # The outputs read records: they never import the pipeline that fills them.
        ("io", {"pipeline"}),
        ("report", {"pipeline"}),
    ],
)
def test_stated_rules(component, forbidden):
    bad = sorted(
        f"{name} imports {dep}"
        for name, deps in GRAPH.items()
        if _component(name) == component
        for dep in deps
        if _component(dep) in forbidden - {component}
    )
    assert not bad, f"{component} must not import {sorted(forbidden - {component})}:\n" + "\n".join(bad)


def test_the_package_init_imports_leaves_only():
    assert {LAYER[_component(dep)] for dep in GRAPH["selfcal"]} == {0}


# CPU time of the import, not wall time: on a loaded machine (tests run beside other work) the wall time of a
# cold import waits for the CPU, and that says nothing about the cost of importing selfcal.
_PROBE = """
import sys, time
t0 = time.process_time()
import selfcal
dt = time.process_time() - t0
print(dt, " ".join(sorted(m for m in sys.modules if m.startswith("selfcal.") or m in ("cv2", "dask"))))
"""


def _probe() -> tuple[float, set[str]]:
    res = subprocess.run(
        [sys.executable, "-c", _PROBE], capture_output=True, text=True, check=True, timeout=60
    )
    dt, *loaded = res.stdout.split()
    return float(dt), set(loaded)


def test_import_selfcal_loads_the_core_only():
    """``import selfcal`` loads the public core only: no pipeline, no OpenCV (its time, under 0.2 s, is measured
    by benchmarks/import_time.py: speed is checked in benchmarks, not in unit tests)."""
    _, loaded = _probe()
    assert "selfcal.pipeline" not in loaded
    assert "cv2" not in loaded
    assert "dask" not in loaded
    assert {"selfcal.camera", "selfcal.errors", "selfcal.reasons"} <= loaded


@pytest.mark.parametrize("name", ["calibrate", "CalibrationResult", "simulate", "pipeline", "batch"])
def test_lazy_names_resolve(name):
    assert name in dir(selfcal)
    assert getattr(selfcal, name) is not None
    with pytest.raises(AttributeError, match="no attribute 'calibrat'"):
        selfcal.calibrat  # noqa: B018


def test_calibration_result_is_the_record():
    assert selfcal.CalibrationResult is records.CalibrationResult
