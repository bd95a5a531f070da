"""The package's shape, read from its own sources (ast): layers, import arrows, the root, and
the installed package against the folders (docs/architecture.md, "The layers")."""

import ast
import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: What each layer may import of auvtrack (docs/architecture.md's table), the root package last.
ALLOWED = {
    "core": set(),
    "plant": {"core"},
    "blocks": {"core", "plant"},
    "links": {"core", "plant"},
    "sim": {"core"},
    "hil": {"core", "plant", "blocks", "links", "sim"},
    "experiments": {"core", "plant", "blocks", "sim", "links"},
    "envs": {"core", "plant", "blocks", "experiments"},
    "apps": {"core", "plant", "blocks", "links", "sim", "hil", "experiments", "envs"},
    "testing": {"core", "plant", "blocks", "links", "sim"},
}
#: The parts of ``blocks/``: none imports another (``blocks/__init__.py`` and ``diagram.py``, which
#: wires them into Fig. 2, sit above them). Navigation must not lean on the controller, nor the
#: controller on the filters: each is swapped without the other.
BLOCK_PARTS = ("guidance", "control", "navigation", "environment")


def _build_backend():
    """``_build/backend.py``, loaded from its file (it is no module of the package)."""
    sys.path.insert(0, str(ROOT / "_build"))
    try:
        spec = importlib.util.spec_from_file_location("auvtrack_build_backend", ROOT / "_build" / "backend.py")
        backend = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(backend)
    finally:
        sys.path.pop(0)
    return backend


#: The folders that are not the package: the build backend's set, so the two cannot disagree.
NOT_PACKAGE = _build_backend().NOT_PACKAGE


def _modules():
    """``{dotted name: (path, ast tree)}`` for every module of the package."""
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT)
        if rel.parts[0] in NOT_PACKAGE or any(p.startswith(".") for p in rel.parts):
            continue
        if len(rel.parts) > 1 and not (ROOT / rel.parts[0] / "__init__.py").exists():
            continue                          # a folder that is no package (a loop cache put in the tree)
        parts = ("auvtrack",) + rel.with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = (path, ast.parse(path.read_text(), str(path)))
    return out


def _resolve(module, node, is_package):
    """The auvtrack modules one import statement names (relative imports resolved)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "auvtrack"]
    base = module.split(".") if is_package else module.split(".")[:-1]
    if node.level:
        base = base[:len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if target.split(".")[0] != "auvtrack":
        return []
    return [target] + [f"{target}.{a.name}" for a in node.names]


def _layer(module):
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


#: Modules allowed to import auvtrack inside functions: the command line imports the layers a
#: command runs in that command (and an argument's check in that check), so that ``auvtrack
#: --help`` imports none of them. Nothing but ``__main__`` imports it, so no cycle hides there
#: (test_no_import_cycle_and_none_hidden_in_a_function checks that too).
#: The pytest plugin too: pytest loads it in every run (in the controller of ``pytest -n`` as well,
#: which runs no test), and it imports the layers in the fixtures that use them.
LAZY_IMPORTERS = {"auvtrack.apps.cli", "auvtrack.testing.plugin"}


#: The tables of a package that imports its names when first used (PEP 562): ``{name: module}``,
#: each module relative to the package (``"runs"``, ``".plant"``).
LAZY_TABLES = ("_EXPORTS", "_LAYERS")


def _lazy_targets(name, tree):
    """The modules a package's lazy tables name (:data:`LAZY_TABLES`): its imports, made when
    first used, counted as the imports they are."""
    found = set()
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id in LAZY_TABLES for t in node.targets):
            table = eval(compile(ast.Expression(node.value), "<table>", "eval"), {"dict": dict})  # noqa: S307 (our source)
            found.update(f"{name}.{module.lstrip('.')}" for module in table.values())
    return found


def _imports():
    mods = _modules()
    edges, nested = {}, []
    for name, (path, tree) in mods.items():
        is_package = path.name == "__init__.py"
        targets = {t for t in _lazy_targets(name, tree) if t in mods} if is_package else set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                found = [t for t in _resolve(name, node, is_package) if t in mods]
                targets.update(found)
                if found and node.col_offset > 0 and name not in LAZY_IMPORTERS:
                    nested.append(f"{path.relative_to(ROOT)}:{node.lineno}")
        edges[name] = targets - {name}
    return mods, edges, nested


def test_the_lazy_packages_tables_are_read_as_imports():
    _, edges, _ = _imports()
    assert {"auvtrack.experiments.runs", "auvtrack.experiments.folders"} <= edges["auvtrack.experiments"]
    assert {"auvtrack.experiments.campaign.execution", "auvtrack.experiments.campaign.uptodate"} \
        <= edges["auvtrack.experiments.campaign"]
    assert {"auvtrack.plant", "auvtrack.hil", "auvtrack.experiments.campaign"} <= edges["auvtrack"]


def test_no_import_goes_up_a_layer():
    mods, edges, _ = _imports()
    wrong = []
    for src, targets in edges.items():
        layer = _layer(src)
        if layer in ("", "__main__"):          # the root package and __main__ sit on top of everything
            continue
        for dst in targets:
            if _layer(dst) not in ALLOWED[layer] | {layer}:
                wrong.append(f"{src} -> {dst}")
    assert not wrong, "imports against the layer table (docs/architecture.md): " + ", ".join(sorted(wrong))


def _block_part(module):
    parts = module.split(".")
    return parts[2] if len(parts) > 2 and parts[1] == "blocks" and parts[2] in BLOCK_PARTS else None


def test_the_parts_of_blocks_import_none_of_each_other():
    _, edges, _ = _imports()
    assert {p.name for p in (ROOT / "blocks").iterdir() if (p / "__init__.py").exists()} == set(BLOCK_PARTS)
    wrong = sorted(f"{src} -> {dst}" for src, targets in edges.items() for dst in targets
                   if _block_part(src) and _block_part(dst) and _block_part(src) != _block_part(dst))
    assert not wrong, ("a part of blocks/ (guidance, control, navigation, environment) imports another; "
                       "share the function through core or plant instead: " + ", ".join(wrong))


def test_no_import_cycle_and_none_hidden_in_a_function():
    mods, edges, nested = _imports()
    assert not nested, "imports of auvtrack inside functions (they hide cycles): " + ", ".join(nested)
    importers = {m for m, ts in edges.items() for lazy in LAZY_IMPORTERS if lazy in ts}
    assert importers <= {"auvtrack.__main__"}, f"{sorted(importers)} import {sorted(LAZY_IMPORTERS)}"
    # a module importing its own package's __init__ is the package being set up, not a cycle
    graph = {m: {t for t in ts if not m.startswith(t + ".")} for m, ts in edges.items()}
    state, cycle = {}, []

    def visit(v, stack):
        state[v] = 1
        for w in sorted(graph[v]):
            if state.get(w) == 1:
                cycle.append(stack[stack.index(w):] + [w])
            elif w not in state:
                visit(w, stack + [w])
        state[v] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycle, "import cycles: " + "; ".join(" -> ".join(c) for c in cycle)


def test_the_root_holds_only_the_package_entry_points():
    loose = sorted(p.name for p in ROOT.glob("*.py"))
    assert loose == ["__init__.py", "__main__.py"], loose
    layers = sorted(p.name for p in ROOT.iterdir() if (p / "__init__.py").exists())
    assert layers == sorted(ALLOWED), f"package folders {layers} against the layer table {sorted(ALLOWED)}"


def test_no_function_shadows_the_module_it_lives_in():
    mods, _, _ = _imports()
    shadowed = []
    for name, (path, tree) in mods.items():
        if path.name != "__init__.py":
            continue
        for node in tree.body:
            if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module:
                if any(a.name == node.module.split(".")[0] and (a.asname or a.name) == a.name for a in node.names):
                    shadowed.append(f"{name}.{node.module}")
    assert not shadowed, "functions re-exported over their own modules: " + ", ".join(shadowed)


def test_every_package_folder_is_in_the_installed_package():
    # the installed (or editable) package must hold every folder with an __init__.py: the
    # build discovers them (_build/backend.py) instead of a list that can miss a new one
    discovered = set(_build_backend().discover_packages(ROOT))
    on_disk = {m for m, (p, _) in _modules().items() if p.name == "__init__.py"}
    assert discovered == on_disk
    for name in sorted(on_disk):
        assert importlib.util.find_spec(name) is not None, f"{name} is not importable from the installation"


def test_import_auvtrack_does_not_import_the_upper_layers():
    # importing auvtrack has no side effects: pymavlink (links) and the applications stay out
    import subprocess

    upper = ["auvtrack.links", "auvtrack.hil", "auvtrack.apps", "auvtrack.experiments", "pymavlink"]
    code = f"import sys, auvtrack; print([m for m in {upper!r} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "[]", (out.stdout, out.stderr[-500:])
