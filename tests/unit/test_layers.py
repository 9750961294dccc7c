"""The layers of docs/development.md point one way: every sonine import, at any depth of a module,
is of its own layer or a lower one (kernels < core < public API < sweep/report/paper/CLI)."""

from pathlib import Path

from sonine import _jit

SRC = Path(__file__).resolve().parents[2] / "src" / "sonine"

#: The modules of each layer, bottom up: a name matches itself and its submodules.
LAYERS = [
    ("kernels", ["sonine._jit", "sonine._validate", "sonine._version", "sonine._json", "sonine._forkserver",
                 "sonine.dsmc.rng", "sonine.dsmc.rules", "sonine.dsmc.kernels", "sonine.dsmc.kernels_noise",
                 "sonine.dsmc.kernels_parallel", "sonine.dsmc.kernels_halves", "sonine.dsmc.philox",
                 "sonine.theory.boltzmann._kernels"]),
    ("core", ["sonine.theory", "sonine.stats", "sonine.dsmc", "sonine.cache"]),
    ("public API", ["sonine.models", "sonine.analysis", "sonine"]),
    ("top", ["sonine.sweep", "sonine.report", "sonine.paper", "sonine.cli"]),
]


def layer_of(module: str) -> int:
    best, level = -1, None
    for i, (_, names) in enumerate(LAYERS):
        for name in names:
            if (module == name or module.startswith(name + ".")) and len(name) > best:
                best, level = len(name), i
    assert level is not None, module
    return level


def module_name(path: Path) -> str:
    return _jit._module_name(path.resolve())


def imports(path: Path) -> set[str]:
    """The sonine modules ``path`` imports from, at any depth (the resolution the JIT cache keys use)."""
    return {module_name(f) for f in _jit._imported_files(path.resolve())}


def test_no_module_imports_from_a_higher_layer():
    upward = []
    for path in sorted(SRC.rglob("*.py")):
        here = module_name(path)
        for target in imports(path):
            if layer_of(target) > layer_of(here):
                upward.append(f"{here} ({LAYERS[layer_of(here)][0]}) imports {target} ({LAYERS[layer_of(target)][0]})")
    assert not upward, "\n".join(upward)


def test_the_imports_have_no_circle():
    """No module reaches itself through the modules it imports (at any depth of a module, lazy imports too)."""
    graph = {}
    for path in sorted(SRC.rglob("*.py")):
        here = module_name(path)
        graph[here] = {t for t in imports(path) if t != here}

    def parent_package(name, target):
        return name.startswith(target + ".")  # a package's __init__ run on the way, not a dependency

    state, stack, circles = {}, [], []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if parent_package(node, nxt):
                continue
            if state.get(nxt) == 1:
                circles.append(" -> ".join(stack[stack.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    assert not circles, "\n".join(circles)
