"""The package's shape, read from its source with `ast`: no import cycles, no private name
taken across modules, function-level imports only where they keep start-up fast, and a
README *Layout* that names every module."""

import ast
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "jkr_jax"
# The command line imports the library inside its commands so that `jkr-jax --help`
# answers at once (`jkr_jax._commands._shared`, first paragraph): the only place where
# function-level imports of the package are allowed.
LAZY = ("jkr_jax._commands.",)


def _module_name(path: pathlib.Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, pathlib.Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _target(module: str, path: pathlib.Path, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(modules):
    """``(importer, imported module, names, function-level, line)`` for every import of
    the package by the package; ``names`` the names taken (empty for module imports)."""
    found = []
    for module, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        inner = {
            id(node)
            for function in ast.walk(tree)
            if isinstance(function, ast.FunctionDef | ast.AsyncFunctionDef)
            for node in ast.walk(function)
        }
        for node in ast.walk(tree):
            lazy = id(node) in inner
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.split(".")[0] == "jkr_jax":
                        found.append((module, alias.name, (), lazy, node.lineno))
            elif isinstance(node, ast.ImportFrom):
                target = _target(module, path, node)
                if target.split(".")[0] != "jkr_jax":
                    continue
                names = []
                for alias in node.names:
                    if f"{target}.{alias.name}" in modules:  # a module, not a name
                        found.append((module, f"{target}.{alias.name}", (), lazy, node.lineno))
                    else:
                        names.append(alias.name)
                if names:
                    found.append((module, target, tuple(names), lazy, node.lineno))
    return found


def _edges(modules, imports):
    """Import edges, with the implicit ones: importing ``a.b.c`` runs ``a.b``'s
    ``__init__`` first (the root package, the public surface above everything, aside)."""
    edges = {m: set() for m in modules}
    for importer, imported, _, _, _ in imports:
        parts = imported.split(".")
        for n in range(2, len(parts) + 1):
            step = ".".join(parts[:n])
            inside = importer == step or importer.startswith(step + ".")
            if step in modules and step != importer and (n == len(parts) or not inside):
                edges[importer].add(step)
        if imported == "jkr_jax":
            edges[importer].add("jkr_jax")
    return edges


def _cycles(edges) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


MODULES = _modules()
IMPORTS = _imports(MODULES)


def test_the_package_has_no_import_cycles():
    assert _cycles(_edges(MODULES, IMPORTS)) == []


def test_the_cycle_finder_finds_a_cycle():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(edges) == [["a", "b", "c"]]
    modules = {"jkr_jax._p": None, "jkr_jax._p._m": None, "jkr_jax._q": None}
    imports = [("jkr_jax._q", "jkr_jax._p._m", ("f",), False, 1)]
    imports += [("jkr_jax._p", "jkr_jax._q", ("g",), False, 1)]  # _p's __init__ imports _q
    assert _cycles(_edges(modules, imports)) == [["jkr_jax._p", "jkr_jax._q"]]


def test_no_module_takes_a_private_name_of_another():
    taken = [
        f"{importer}:{line} takes {name} from {imported}"
        for importer, imported, names, _, line in IMPORTS
        for name in names
        if name.startswith("_") and not name.startswith("__")
    ]
    assert taken == []


def test_no_module_reads_a_private_attribute_of_another():
    """``inv._x`` on a module imported under a name hides a private name as well."""
    read = []
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        aliases = {
            alias.asname or alias.name
            for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom)
            and _target(module, path, node).split(".")[0] == "jkr_jax"
            for alias in node.names
            if f"{_target(module, path, node)}.{alias.name}" in MODULES
        }
        aliases |= {"jj"} if "import jkr_jax as jj" in path.read_text(encoding="utf-8") else set()
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
            ):
                read.append(f"{module}:{node.lineno} reads {node.value.id}.{node.attr}")
    assert read == []


def test_function_level_imports_only_where_they_keep_start_up_fast():
    lazy = [
        f"{importer}:{line} imports {imported}"
        for importer, imported, _, is_lazy, line in IMPORTS
        if is_lazy and not importer.startswith(LAZY)
    ]
    assert lazy == []


def _layout_entries() -> list[str]:
    """The entries of the tree in README's *Layout*: a line that starts two spaces in,
    with the more indented lines that continue it."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    match = re.search(r"^## Layout\n.*?^```\n(.*?)^```", readme, re.S | re.M)
    assert match, "README.md has no '## Layout' section with a tree"
    entries = []
    for line in match.group(1).splitlines():
        if re.match(r"^  \S", line):
            entries.append(line)
        elif entries and line.startswith("   "):
            entries[-1] += "\n" + line
    return entries


@pytest.mark.parametrize(
    "module", sorted(m for m in MODULES if m != "jkr_jax"), ids=lambda m: m.removeprefix("jkr_jax.")
)
def test_the_readme_layout_names_every_module(module):
    """A top-level module appears as ``_creep.py``; a subpackage as ``_inverse/``, each of
    its modules by name in that entry (``_path``)."""
    entries = _layout_entries()
    rel = module.removeprefix("jkr_jax.").replace(".", "/")
    if MODULES[module].name == "__init__.py":
        assert any(e.split()[0] == f"{rel}/" for e in entries), f"{rel}/ is not in Layout"
        return
    if "/" not in rel:
        assert any(re.search(rf"(?<![\w/]){re.escape(rel)}\.py\b", e) for e in entries), (
            f"{rel}.py is not in README's Layout"
        )
        return
    folder, leaf = rel.rsplit("/", 1)
    entry = next((e for e in entries if e.split()[0] == f"{folder}/"), None)
    assert entry is not None, f"{folder}/ is not in README's Layout"
    assert re.search(rf"(?<!\w){re.escape(leaf)}\b", entry), (
        f"{rel}.py is not named in the {folder}/ entry of README's Layout"
    )
