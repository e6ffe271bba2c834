"""The package's layers (docs/ARCHITECTURE.md, "Layers"): every import of taichi_dem, at the
top of a module or inside a function, runs down the layer order, and no modules import each
other in a circle. Read from the source with ``ast``: nothing is imported or run."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "taichi_dem"

# Bottom first. Folders on one line are side by side: they may not import each other.
LAYERS = [
    ["core"],
    ["parts"],
    ["config"],
    ["files"],
    ["setup"],
    ["engine"],
    ["analysis", "models"],
    ["trajectory", "render"],
    ["interop", "runs", "api"],
    ["interactive", "study", "bench"],
    ["cli"],
]
RANK = {folder: rank for rank, row in enumerate(LAYERS) for folder in row}


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that module `name` imports, anywhere in its source."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package[: len(package) - node.level + 1]
                base = ".".join(up + ([node.module] if node.module else []))
            targets = [f"{base}.{alias.name}" for alias in node.names] + [base]
        else:
            continue
        for target in targets:
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != name and target.startswith("taichi_dem"):
                found.add(target)
                break
    return found


def _folder(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in RANK) else None


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def test_every_folder_of_the_package_has_a_layer():
    folders = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert folders == set(RANK), "a folder is missing from LAYERS, or LAYERS names a gone one"
    loose = sorted(p.name for p in PACKAGE.glob("*.py") if p.name != "__init__.py")
    assert loose == [], f"modules outside every layer: {loose}"


def test_imports_run_down_the_layers():
    upward = []
    for module, targets in _graph().items():
        here = _folder(module)
        for target in targets:
            there = _folder(target)
            if here is None or there is None or here == there:
                continue
            if RANK[there] >= RANK[here]:
                upward.append(f"{module} -> {target}")
    assert upward == [], "imports up or sideways across the layers:\n" + "\n".join(sorted(upward))


def test_no_modules_import_each_other_in_a_circle():
    graph = _graph()
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    circles = []

    def visit(node, path):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                circles.append(" -> ".join(path[path.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert circles == [], "import circles:\n" + "\n".join(circles)


def test_the_engine_imports_no_application():
    apps = {"bench", "cli", "study", "interop", "interactive", "runs"}
    bad = [f"{m} -> {t}" for m, ts in _graph().items() if _folder(m) == "engine"
           for t in ts if _folder(t) in apps]
    assert bad == []
