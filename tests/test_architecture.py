"""The package's structure: its import graph (imports inside functions count too) has no
circle and no upward import between the layers, and no module uses another's private names."""

from __future__ import annotations

import ast
from pathlib import Path

import optiporous

ROOT = Path(optiporous.__file__).parent


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _graph() -> dict[str, set[str]]:
    modules = {_module(p): p for p in ROOT.rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for m, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                # "from a.b import c": the module a.b, or a.b.c where c is a module
                names = [
                    f"{node.module}.{a.name}"
                    if f"{node.module}.{a.name}" in modules
                    else node.module
                    for a in node.names
                ]
            for name in names:
                if name in modules and name != m and not name == "optiporous":
                    graph[m].add(name)
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n) :] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_the_package_has_no_import_circle():
    graph = _graph()
    assert len(graph) > 50 and graph["optiporous.cli"]  # the walk found the package
    circle = _cycle(graph)
    assert circle is None, "import circle: " + " -> ".join(circle)


def test_the_circle_finder_finds_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


#: The layers of the package, lowest first: a module imports its own layer or lower ones.
LAYERS = (
    ("optiporous.errors", "optiporous.io", "optiporous.fixedmath", "optiporous.texture"),
    ("optiporous.config",),
    ("optiporous.packing",),
    ("optiporous.geometry",),
    ("optiporous.solver",),
    ("optiporous.job", "optiporous.vtk"),
    ("optiporous.analysis", "optiporous.study"),
    ("optiporous.optimize",),
    ("optiporous.cli", "optiporous.__main__", "optiporous.api"),
)


def _layer(module: str) -> int:
    if module == "optiporous":  # the package's face: its API is loaded on first use
        return len(LAYERS)
    for i, prefixes in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return i
    return 0


def test_no_module_imports_a_higher_layer():
    up = sorted(
        f"{m} -> {d}" for m, deps in _graph().items() for d in deps if _layer(d) > _layer(m)
    )
    assert not up, "upward imports: " + "; ".join(up)


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _private_uses(module: str, tree: ast.AST, modules: set[str]) -> list[str]:
    """Private names of other modules that ``module`` uses: ``from m import _name`` (``_name``
    not a module), ``alias._name`` on an imported module, and private modules imported from
    outside their package (its sub-packages count as inside)."""

    def inside(package: str) -> bool:
        return module.startswith(package + ".")

    aliases: dict[str, str] = {}
    found = []
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.ImportFrom)
            and node.module
            and node.level == 0
            and node.module.startswith("optiporous")
        ):
            for a in node.names:
                full = f"{node.module}.{a.name}"
                if full in modules:  # a module
                    aliases[a.asname or a.name] = full
                    if _private(a.name) and not inside(node.module):
                        found.append(f"{module}: imports {full} from outside its package")
                elif _private(a.name):
                    found.append(f"{module}: from {node.module} import {a.name}")
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name in modules and a.asname:
                    aliases[a.asname] = a.name
                    if _private(a.name.rsplit(".", 1)[-1]) and not inside(a.name.rsplit(".", 1)[0]):
                        found.append(f"{module}: imports {a.name} from outside its package")
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and _private(node.attr)
            and isinstance(node.value, ast.Name)
            and node.value.id in aliases
        ):
            found.append(
                f"{module}: {node.value.id}.{node.attr} "
                f"({aliases[node.value.id]}, line {node.lineno})"
            )
    return found


def test_no_module_uses_another_modules_private_names():
    modules = {_module(p): p for p in ROOT.rglob("*.py")}
    found = [
        f
        for m, path in sorted(modules.items())
        for f in _private_uses(m, ast.parse(path.read_text(encoding="utf-8")), set(modules))
    ]
    assert not found, "private names used across modules:\n" + "\n".join(found)


def test_the_private_name_finder_finds_them():
    modules = {"optiporous.a.m", "optiporous.a._k", "optiporous.b.n"}
    code = (
        "from optiporous.a import _k\nfrom optiporous.a.m import _helper\n"
        "import optiporous.a._k as k\nk._fill()\n_k.fill()\n"
    )
    assert _private_uses("optiporous.a.m", ast.parse(code), modules) == [
        "optiporous.a.m: from optiporous.a.m import _helper",
        "optiporous.a.m: k._fill (optiporous.a._k, line 4)",
    ]
    outside = _private_uses("optiporous.b.n", ast.parse("from optiporous.a import _k\n"), modules)
    assert outside == ["optiporous.b.n: imports optiporous.a._k from outside its package"]


MAX_FUNCTION_LINES = 80  # of code: the docstring does not count
MAX_MODULE_LINES = 500  # unless the module's docstring says why ("Why one module")


def _is_kernel(node: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    return any("jit" in ast.unparse(d) for d in node.decorator_list)


def _code_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    n = node.end_lineno - node.lineno + 1
    first = node.body[0]
    if (
        isinstance(first, ast.Expr)
        and isinstance(first.value, ast.Constant)
        and isinstance(first.value.value, str)
    ):
        n -= first.end_lineno - first.lineno + 1
    return n


def test_functions_are_short_enough_to_read_at_once():
    long = []
    for path in sorted(ROOT.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (
                isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
                and not _is_kernel(node)
                and _code_lines(node) > MAX_FUNCTION_LINES
            ):
                long.append(f"{_module(path)}:{node.name} ({_code_lines(node)} lines)")
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines of code: " + ", ".join(long)


def test_a_module_over_500_lines_says_why():
    big = []
    for path in sorted(ROOT.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        if len(text.splitlines()) > MAX_MODULE_LINES and "Why one module" not in (
            ast.get_docstring(ast.parse(text)) or ""
        ):
            big.append(f"{_module(path)} ({len(text.splitlines())} lines)")
    assert not big, "modules over 500 lines without a reason at their top: " + ", ".join(big)


def test_the_solver_is_handed_its_inputs():
    """The solver imports nothing of the geometry or the packing (issue 15: it receives a
    sample and a radiation surface built by the geometry)."""
    reach = sorted(
        f"{m} -> {d}"
        for m, deps in _graph().items()
        for d in deps
        if m.startswith("optiporous.solver")
        and d.startswith(("optiporous.geometry", "optiporous.packing"))
    )
    assert not reach, "the solver reaches into: " + "; ".join(reach)
