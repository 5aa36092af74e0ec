"""The package's layout rules, checked on its source: imports point one way (no cycle, counting
function-local imports), no module over 500 lines, no class over 250, no driver function over
80 lines of code, and the physics (jaxgrow.tube) and generic solvers import nothing from the drivers."""

import ast
import pathlib

PKG = pathlib.Path(__file__).resolve().parents[1] / "jaxgrow"


def _modules():
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(parts), path


def _imports(name, path):
    """Modules of jaxgrow that ``name`` imports (anywhere in the file)."""
    tree = ast.parse(path.read_text())
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            continue
        found.update(t for t in targets if t.startswith("jaxgrow"))
    return found


def _graph():
    mods = dict(_modules())
    graph = {}
    for name, path in mods.items():
        deps = set()
        for t in _imports(name, path):
            while t and t not in mods:
                t = t.rsplit(".", 1)[0] if "." in t else ""
            if t and t != name and not name.startswith(t + "."):  # a package's own __init__
                deps.add(t)
        graph[name] = deps
    return graph


def test_no_import_cycle():
    graph = _graph()
    state, stack = {}, []

    def visit(n):
        state[n] = "open"
        stack.append(n)
        for d in sorted(graph[n]):
            if state.get(d) == "open":
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(d):] + [d]))
            if d not in state:
                visit(d)
        stack.pop()
        state[n] = "done"

    for n in sorted(graph):
        if n not in state:
            visit(n)


def test_physics_and_solvers_do_not_import_drivers_or_facades():
    graph = _graph()
    upper = ("jaxgrow.drivers", "jaxgrow.model", "jaxgrow.contact_tube", "jaxgrow.cli")
    for name, deps in graph.items():
        if name.startswith(("jaxgrow.tube", "jaxgrow.solvers")):
            bad = [d for d in deps if d.startswith(upper)]
            assert not bad, f"{name} imports {bad}"
        if name.startswith("jaxgrow.drivers"):
            bad = [d for d in deps if d.startswith(upper[1:])]
            assert not bad, f"{name} imports {bad}"


def test_sizes_of_modules_classes_and_driver_functions():
    for name, path in _modules():
        text = path.read_text()
        assert text.count("\n") <= 500, f"{name}: {text.count(chr(10))} lines"
        for node in ast.walk(ast.parse(text)):
            size = getattr(node, "end_lineno", 0) - getattr(node, "lineno", 0) + 1
            if isinstance(node, ast.ClassDef):
                assert size <= 250, f"{name}.{node.name}: {size} lines"
            if name.startswith("jaxgrow.drivers") and isinstance(node, ast.FunctionDef):
                body = node.body[1:] if ast.get_docstring(node) else node.body
                code = node.end_lineno - body[0].lineno + 1  # the docstring not counted
                assert code <= 80, f"{name}.{node.name}: {code} lines of code"


def test_import_loads_no_backend_library():
    """``import jaxgrow`` (and building the CLI's parser) loads no solver library: klujax sets
    JAX to float64 and the CPU platform on import, and PARDISO is CPU-only, so a GPU backend
    must be free to run without them. Checked in a fresh process."""
    import subprocess
    import sys

    code = ("import sys, jaxgrow, jaxgrow.cli, jaxgrow.solvers.backends; "
            "print(sorted(m for m in ('klujax', 'pardiso_mkl_jax', 'scipy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
