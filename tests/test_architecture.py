"""docs/architecture.md cannot drift from the code, and the tree keeps its layers.

- Every public name in the doc's module table is importable where the doc says.
- Every module of lipgl has ``__all__``, and every name in it exists.
- No module passes ~600 lines, and no function (methods and nested ones too) 100.
- Imports sit at the top of a module, except the optional or GL start-up ones.
- A layer imports only from itself and the layers listed before it; the package root
  ``lipgl`` (the API layer over all of them) is imported by no module of the package,
  save for its version string (see ``ROOT_NAMES_ALLOWED``).
- No two modules of lipgl import each other, directly or round a longer circle.
- Every exception class lipgl defines is a ``LipglError`` (a warning: a ``LipglWarning``),
  save for the few listed in ``OUTSIDE_THE_TREE`` with the reason.
"""

import ast
import importlib
import inspect
import re
from pathlib import Path

import pytest

from lipgl.errors import LipglError, LipglWarning

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "lipgl"
DOC = ROOT / "docs" / "architecture.md"

MAX_LINES = 600
#: no function (method, nested function) of lipgl is longer than this
MAX_FUNCTION_LINES = 100
#: imported inside functions on purpose: GL start-up and the optional tracking, Ray, speech
#: and app extras
LAZY_IMPORTS = {"moderngl", "mediapipe", "ray", "pocketsphinx", "pykakasi", "gradio"}

#: the doc's layer table, in order: a module may import from its own layer and earlier ones
LAYERS = [
    {
        "lipgl.errors",
        "lipgl._checks",
        "lipgl._io",
        "lipgl._signals",
        "lipgl._temps",
        "lipgl.geometry",
        "lipgl.settings",
        "lipgl.video",
    },
    {"lipgl.model"},
    {"lipgl.gl"},
    {"lipgl.drive"},
    {"lipgl.synth"},
    {"lipgl.realface"},
    {"lipgl.speech"},
    {"lipgl.dub"},
    {"lipgl.eval"},
    {"lipgl.demo", "lipgl.overlay", "lipgl.batch", "lipgl.cli", "lipgl.testing", "lipgl.app"},
    {"lipgl._program"},  # the program: stdlib only, then lipgl.cli.main (after its handlers)
    {"lipgl"},  # the package itself: the public API over every layer (imported lazily)
]


def _modules() -> list[str]:
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__main__":
            continue
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def _path(module: str) -> Path:
    base = ROOT.joinpath(*module.split("."))
    return base / "__init__.py" if base.is_dir() else base.with_suffix(".py")


def _is_module(name: str) -> bool:
    base = ROOT.joinpath(*name.split("."))
    return base.is_dir() or base.with_suffix(".py").is_file()


#: The only names a module of the package may take from the package root ``lipgl``: its
#: version string is data of the package, not code of a layer (``lipgl --version`` prints it,
#: and ``lipgl/__init__.py`` is already running whenever a submodule is imported). Anything
#: else (``import lipgl``, ``from lipgl import Synthesizer``) reaches into the API layer,
#: whose lazy names hide the layer they come from: import the defining module instead.
#: ``from lipgl import video`` and ``import lipgl.video as v`` import the submodule, checked
#: like any other import. The root itself (``lipgl/__init__.py``) is the API: its
#: TYPE_CHECKING imports name every layer, and it imports them only when a name is asked for.
ROOT_NAMES_ALLOWED = {"__version__"}


def _layer(module: str) -> int:
    if module == "lipgl":
        return len(LAYERS) - 1
    for rank, layer in enumerate(LAYERS):
        if any(module == top or module.startswith(top + ".") for top in layer):
            return rank
    raise AssertionError(f"{module} is in no layer of LAYERS: add it to the doc and the test")


def _doc_table() -> list[tuple[str, list[str]]]:
    text = DOC.read_text(encoding="utf-8")
    section = text[text.index("## Modules") :]
    section = section[: section.index("\n## ", 3)]
    rows = []
    for line in section.splitlines():
        match = re.match(r"^\| `(lipgl[\w.]*)` \|[^|]*\| (.*) \|$", line)
        if match:
            rows.append((match.group(1), re.findall(r"`(\w+)`", match.group(2))))
    return rows


def test_doc_lists_every_module():
    listed = {module for module, _ in _doc_table()}
    # packages whose __init__ only groups modules need no row of their own
    groups = {"lipgl.model", "lipgl.gl", "lipgl.realface", "lipgl.eval"}
    missing = sorted(set(_modules()) - listed - groups)
    assert not missing, f"docs/architecture.md's module table lacks {missing}"


@pytest.mark.parametrize("module,names", _doc_table(), ids=lambda v: str(v)[:40])
def test_doc_names_are_importable_where_it_says(module, names):
    mod = importlib.import_module(module)
    assert names, f"{module}: the doc row names nothing"
    for name in names:
        assert hasattr(mod, name), f"docs/architecture.md: {module} has no {name}"


@pytest.mark.parametrize("module", _modules())
def test_every_module_declares_its_public_names(module):
    mod = importlib.import_module(module)
    assert hasattr(mod, "__all__"), f"{module} has no __all__"
    for name in mod.__all__:
        assert hasattr(mod, name), f"{module}.__all__ names {name}, which is not there"


@pytest.mark.parametrize("module", _modules())
def test_modules_stay_small(module):
    lines = _path(module).read_text(encoding="utf-8").count("\n")
    assert lines <= MAX_LINES, f"{module} has {lines} lines (limit {MAX_LINES}): split it"


def _long_functions(path: Path) -> list[str]:
    """``file:line name (N lines)`` for each function of ``path`` over the limit.

    Every ``def`` and ``async def`` counts, methods and nested functions too, from its
    ``def`` line to its last (decorators left out, its docstring in).
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            length = node.end_lineno - node.lineno + 1
            if length > MAX_FUNCTION_LINES:
                where = f"{path.relative_to(ROOT)}:{node.lineno}"
                found.append(f"{where} {node.name} ({length} lines)")
    return found


def test_functions_stay_short():
    long = [found for path in sorted(PACKAGE.rglob("*.py")) for found in _long_functions(path)]
    assert not long, (
        f"functions over {MAX_FUNCTION_LINES} lines (split each into steps that read as "
        "one idea): " + "; ".join(long)
    )


def _imports(tree: ast.Module):
    """(node, at module level?) for every import; TYPE_CHECKING blocks count as top level."""
    top = set()
    for node in tree.body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            top.add(node)
        elif isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            top.update(n for n in node.body if isinstance(n, ast.Import | ast.ImportFrom))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node, node in top


def _imported(node) -> list[str]:
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if node.level:  # relative imports are not used in lipgl
        return ["." * node.level + (node.module or "")]
    base = node.module or ""
    if base == "lipgl":  # from lipgl import video -> lipgl.video; __version__ -> lipgl
        return [
            f"lipgl.{alias.name}" if _is_module(f"lipgl.{alias.name}") else "lipgl"
            for alias in node.names
        ]
    return [base]


@pytest.mark.parametrize("module", _modules())
def test_imports_are_at_the_top(module):
    tree = ast.parse(_path(module).read_text(encoding="utf-8"))
    for node, at_top in _imports(tree):
        names = _imported(node)
        assert not any(n.startswith(".") for n in names), f"{module}: relative import"
        if not at_top:
            roots = {n.split(".")[0] for n in names}
            assert roots <= LAZY_IMPORTS, (
                f"{module}, line {node.lineno}: import of {names} inside a function; only "
                f"{sorted(LAZY_IMPORTS)} may be imported lazily"
            )


def _from_root(node) -> set[str]:
    """What an import statement takes from the package root itself (not from a submodule)."""
    if isinstance(node, ast.Import):
        return {"lipgl" for alias in node.names if alias.name == "lipgl"}  # import lipgl [as x]
    if node.module == "lipgl" and not node.level:
        return {alias.name for alias in node.names if not _is_module(f"lipgl.{alias.name}")}
    return set()


@pytest.mark.parametrize("module", _modules())
def test_layers_import_only_downwards(module):
    rank = _layer(module)
    tree = ast.parse(_path(module).read_text(encoding="utf-8"))
    for node, _ in _imports(tree):
        taken = _from_root(node) - ROOT_NAMES_ALLOWED
        assert module == "lipgl" or not taken, (
            f"{module}, line {node.lineno}: takes {sorted(taken)} from the package root lipgl, "
            "the API layer over every layer; import the module that defines it (for the "
            "package's folder: Path(__file__))"
        )
        for name in _imported(node):
            if not name.startswith("lipgl.") or module == "lipgl":
                continue
            assert _layer(name) <= rank, (
                f"{module} (layer {rank}) imports {name} (layer {_layer(name)}), a layer "
                "built on it; move the shared code down"
            )


def _import_graph() -> dict[str, dict[str, int]]:
    """module -> {lipgl module it imports: line of the first such import}, read statically.

    Every import statement counts, wherever it stands: at module level, under ``if
    TYPE_CHECKING:`` (a circle for type checkers and readers even if not at run time) and
    inside functions (lazy imports of lipgl modules are refused by
    test_imports_are_at_the_top anyway; counting them here means a lazy import cannot hide
    a circle). ``from a.b import c`` is an edge to ``a.b.c`` when that is a module, else to
    ``a.b``. Python's own import of a module's parent packages (``lipgl.model.fit`` runs
    ``lipgl/__init__.py`` and ``lipgl/model/__init__.py`` first) is no edge: the module
    states no dependency on them.
    """
    graph = {}
    for module in _modules():
        edges: dict[str, int] = {}
        for node in ast.walk(ast.parse(_path(module).read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                targets = [
                    f"{node.module}.{alias.name}"
                    if _is_module(f"{node.module}.{alias.name}")
                    else node.module
                    for alias in node.names
                ]
            else:
                continue
            for target in targets:
                if target.split(".")[0] == "lipgl" and target != module:
                    edges.setdefault(target, node.lineno)
        graph[module] = edges
    return graph


def _cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """Import circles of ``graph``, each as the modules in import order (the first repeated).

    A depth-first search: every edge back to a module still on the search path closes one
    circle, so a graph has none exactly when this list is empty.
    """
    found, state, path = [], {}, []

    def visit(module: str) -> None:
        state[module] = "open"
        path.append(module)
        for target in sorted(graph.get(module, {})):
            if state.get(target) == "open":
                found.append(path[path.index(target) :] + [target])
            elif target not in state:
                visit(target)
        path.pop()
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module)
    return found


def test_the_cycle_finder_finds_circles_and_only_circles():
    assert _cycles({"a": {"b": 1}, "b": {"c": 2}, "c": {"a": 3}, "d": {"a": 4}}) == [
        ["a", "b", "c", "a"]
    ]
    assert _cycles({"a": {"b": 1, "c": 1}, "b": {"c": 2}, "c": {}}) == []


def test_no_module_imports_itself_round_a_circle():
    graph = _import_graph()
    circles = [
        " -> ".join(f"{a} (line {graph[a][b]})" for a, b in zip(c, c[1:], strict=False))
        + f" -> {c[-1]}"
        for c in _cycles(graph)
    ]
    assert not circles, (
        "lipgl's modules import each other in a circle (each line number is where that "
        "module imports the next):\n" + "\n".join(circles)
    )


#: Exception classes of lipgl that are not LipglErrors, on purpose. The stops are
#: BaseExceptions, like KeyboardInterrupt, so that no ``except Exception`` on the way swallows
#: them and every clean-up runs as for Ctrl-C; the internal one never leaves its module.
OUTSIDE_THE_TREE = {
    "lipgl.cli.main._Terminated": "stop: SIGTERM, raised in the main thread like Ctrl-C",
    "lipgl.batch.jobs.JobStopped": "stop: a running job asked to stop (Ray cancel, SIGTERM)",
    "lipgl.batch.manifest._Bad": (
        "internal: a value's fault, raised by the manifest's private value checks and caught "
        "by parse_options and _job, which make it a Problem of a ManifestError"
    ),
}
STOPS = {name for name, why in OUTSIDE_THE_TREE.items() if why.startswith("stop:")}


def _exception_classes() -> dict[str, type]:
    """``module.QualName`` -> class, for every exception class defined in lipgl.

    Module-level classes and classes nested in them, found by importing every module; a
    class defined inside a function cannot be found so, and is refused (test below).
    """
    found: dict[str, type] = {}

    def walk(namespace, module: str) -> None:
        for value in list(vars(namespace).values()):
            if inspect.isclass(value) and value.__module__ == module and value is not namespace:
                if issubclass(value, BaseException):
                    found[f"{module}.{value.__qualname__}"] = value
                walk(value, module)

    for module in _modules():
        walk(importlib.import_module(module), module)
    return found


def test_every_lipgl_exception_is_a_lipgl_error():
    classes = _exception_classes()
    assert "lipgl.speech.phones.SpeechError" in classes  # the walk reaches the layers' own
    assert "lipgl.batch.manifest.ManifestError" in classes
    outside = {
        name: [base.__name__ for base in cls.__mro__[1:-1]]
        for name, cls in classes.items()
        if name not in OUTSIDE_THE_TREE
        and not issubclass(cls, LipglWarning if issubclass(cls, Warning) else LipglError)
    }
    assert not outside, (
        f"exception classes outside lipgl.errors' tree (their bases): {outside}; derive each "
        "from the fitting LipglError subclass (InputError for a user's bad input), a warning "
        "from LipglWarning, or list it in OUTSIDE_THE_TREE with the reason"
    )
    missing = sorted(set(OUTSIDE_THE_TREE) - set(classes))
    assert not missing, f"OUTSIDE_THE_TREE names classes that are gone: {missing}"
    for name in STOPS:
        assert not issubclass(classes[name], Exception), f"{name} must be a BaseException only"


_EXCEPTION_BASE = r"Error|Exception|Warning|Interrupt|Exit|Stop"


def test_no_exception_class_is_defined_inside_a_function():
    local = []
    for module in _modules():
        for node in ast.walk(ast.parse(_path(module).read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                local += [
                    f"{module}, line {child.lineno}: class {child.name}"
                    for child in ast.walk(node)
                    if isinstance(child, ast.ClassDef)
                    and any(re.search(_EXCEPTION_BASE, ast.unparse(b)) for b in child.bases)
                ]
    assert not local, f"define these at module level (the exception test cannot see them): {local}"
