"""The layout stays true: imports point one way, no cycles, small modules, few lazy imports.

Read from the source with ``ast`` (nothing is imported), counting imports inside functions.
Layers, lowest first: ``util`` < ``core`` < ``mc`` < ``study`` < ``analyses`` < ``perf`` (the
measurement tooling: only ``cli`` imports it); ``figures``
sees only ``util`` (data in, PNG out); ``report`` reads run folders through ``study`` (and
``util``) only: it renders what a run wrote and never simulates; ``cli`` and the package's
``__init__`` may import anything; ``oracle`` imports nothing from the package (its independence
is its purpose).
"""

from __future__ import annotations

import ast
import functools
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hovercraft_jax"

#: what each layer may import from the package (besides itself)
ALLOWED = {
    "util": set(),
    "core": {"util"},
    "mc": {"util", "core"},
    "study": {"util", "core", "mc"},
    "analyses": {"util", "core", "mc", "study", "oracle"},
    "perf": {"util", "core", "mc", "study", "analyses", "oracle"},
    "figures": {"util"},
    "report": {"util", "study"},
    "cli": {"util", "core", "mc", "study", "analyses", "perf", "figures", "report", "oracle", "__init__"},
    "oracle": set(),
    "__init__": {"util", "core", "mc", "study", "analyses"},
}
MAX_LINES = 600
MAX_LOCAL_IMPORTS = 15


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def _imports(path: Path) -> list[tuple[str, bool, int]]:
    """(absolute target module, inside a function, line) of every package import in ``path``."""
    mod = _module_name(path)
    package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: list[tuple[str, bool, int]] = []

    def visit(node: ast.AST, in_func: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = in_func or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")
                    base = base[: len(base) - (child.level - 1)]
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module or ""
                if target.split(".")[0] == "hovercraft_jax":
                    if child.module is None or target == "hovercraft_jax" or child.level and not child.module:
                        # `from . import x`: each name may be a submodule
                        for alias in child.names:
                            sub = f"{target}.{alias.name}"
                            out.append((sub if sub in MODULES else target, in_func, child.lineno))
                    else:
                        out.append((target, in_func, child.lineno))
                else:
                    out.append(("<external>", in_func, child.lineno))
            elif isinstance(child, ast.Import):
                for alias in child.names:
                    name = alias.name if alias.name.split(".")[0] == "hovercraft_jax" else "<external>"
                    out.append((name, in_func, child.lineno))
            visit(child, inner)

    visit(tree, False)
    return out


MODULES = _modules()


def _layer(mod: str) -> str:
    parts = mod.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def _resolve(target: str) -> str:
    """The module a dotted import target names (an attribute import resolves to its module)."""
    while target and target not in MODULES:
        target = target.rpartition(".")[0]
    return target


def test_layers_point_one_way() -> None:
    bad = []
    for mod, path in MODULES.items():
        layer = _layer(mod)
        for target, _, line in _imports(path):
            if target == "<external>":
                continue
            t = _layer(_resolve(target))
            if t != layer and t not in ALLOWED[layer]:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {layer} imports {target} ({t})")
    assert not bad, "imports against the layer order:\n" + "\n".join(bad)


def test_no_import_cycle() -> None:
    graph = {m: sorted({_resolve(t) for t, _, _ in _imports(p) if t != "<external>"} - {m}) for m, p in MODULES.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in graph.get(m, []):
            if state.get(n) == 1:
                return stack[stack.index(n) :] + [n]
            if n not in state:
                found = dfs(n)
                if found:
                    return found
        state[m] = 2
        stack.pop()
        return None

    for m in graph:
        if m not in state:
            cycle = dfs(m)
            assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_few_function_local_imports() -> None:
    local = [f"{p.relative_to(ROOT)}:{line}" for m, p in MODULES.items() for _, inner, line in _imports(p) if inner]
    assert len(local) <= MAX_LOCAL_IMPORTS, f"{len(local)} imports inside functions:\n" + "\n".join(local)


def test_modules_are_small() -> None:
    big = {
        str(p.relative_to(ROOT)): n
        for m, p in MODULES.items()
        if m != "hovercraft_jax.oracle" and (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES
    }
    assert not big, f"modules over {MAX_LINES} lines: {big}"


@pytest.mark.parametrize("path", sorted((ROOT / "tests").rglob("*.py")), ids=lambda p: str(p.relative_to(ROOT)))
def test_tests_import_no_private_name(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("hovercraft_jax"):
            bad += [a.name for a in node.names if a.name.startswith("_")]
            bad += [p for p in (node.module or "").split(".") if p.startswith("_")]
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            base = node.value
            while isinstance(base, ast.Attribute):
                base = base.value
            if isinstance(base, ast.Name) and base.id in _package_aliases(tree):
                bad.append(node.attr)
    assert not bad, f"{path.name} uses private names of the package: {sorted(set(bad))}"


def _package_aliases(tree: ast.AST) -> set[str]:
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("hovercraft_jax"):
            names |= {a.asname or a.name for a in node.names}
        elif isinstance(node, ast.Import):
            names |= {a.asname or a.name for a in node.names if a.name.startswith("hovercraft_jax")}
    return names


def test_oracle_is_independent() -> None:
    deps = [t for t, _, _ in _imports(MODULES["hovercraft_jax.oracle"]) if t != "<external>"]
    assert deps == [], f"oracle.py imports the package: {deps}"


#: calls that open, read or write a file, or build provenance: none in cli/ (a command wires; the
#: run folder, the analyses and the figures do the I/O)
_FILE_CALLS = {
    "open",
    "mkdir",
    "read_text",
    "write_text",
    "read_bytes",
    "write_bytes",
    "unlink",
    "rmtree",
    "atomic_write_text",
    "atomic_write_bytes",
    "atomic_write_with",
    "environment",
    "savez",
    "savez_compressed",
    "dump",
}
#: modules whose use means parsing or writing files: none in cli/
_FILE_MODULES = {"csv", "tomllib", "pickle", "shelve"}


def _called_name(node: ast.Call) -> str | None:
    f = node.func
    return f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None


@pytest.mark.parametrize("path", sorted((PKG / "cli").glob("*.py")), ids=lambda p: p.name)
def test_cli_modules_only_wire(path: Path) -> None:
    """No file access and no metadata building in a CLI module: no call of the names above, no
    ``np.load``/``np.save``, no import of csv/tomllib, no ``meta``-named dict."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            name = _called_name(node)
            base = node.func.value if isinstance(node.func, ast.Attribute) else None
            if name == "open" and base is not None and any(k.arg == "command" for k in node.keywords):
                continue  # RunFolder.open(command=...): the run folder's door, not a file
            if name in _FILE_CALLS or (name in {"load", "save"} and isinstance(base, ast.Name) and base.id == "np"):
                bad.append(f"{path.name}:{node.lineno}: {name}()")
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            bad += [f"{path.name}:{node.lineno}: import {m}" for m in mods if m.split(".")[0] in _FILE_MODULES]
        elif isinstance(node, ast.Assign) and isinstance(node.value, ast.Dict):
            names = [t.id for t in node.targets if isinstance(t, ast.Name)]
            bad += [f"{path.name}:{node.lineno}: {n} = {{...}}" for n in names if "meta" in n]
    assert not bad, "a CLI module does file I/O or builds metadata:\n" + "\n".join(bad)


def test_private_jax_imports_only_in_perf() -> None:
    """JAX's private modules (``jax._src``, ``jaxlib._*``, ``jax._*``) are measurement tooling's
    business: only ``perf`` may import them."""
    bad = []
    for mod, path in MODULES.items():
        if _layer(mod) == "perf":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            for n in names:
                parts = n.split(".")
                if parts[0] in {"jax", "jaxlib"} and any(p.startswith("_") for p in parts[1:]):
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno}: {n}")
    assert not bad, "private JAX imports outside perf/:\n" + "\n".join(bad)


#: an issue number: "issue #12", "issues #7, #17", "issue 14", "(#16)", "#7's"
_ISSUE = re.compile(r"\bissues? #?\d+|\(#\d+\)|#\d+'s\b|\bissues #\d+")
#: where a reader meets the project's text: the package, tests, studies, docs, the README, the
#: reproduction script and a generated report
_TEXT = [
    *sorted(PKG.rglob("*.py")),
    *sorted(p for p in (ROOT / "tests").rglob("*.py") if p.name != "test_architecture.py"),  # its examples aside
    *sorted((ROOT / "studies").rglob("*.toml")),
    *sorted((ROOT / "studies").rglob("*.md")),
    *sorted((ROOT / "docs").rglob("*.md")),
    ROOT / "README.md",
    ROOT / "results" / "reproduce.sh",
    ROOT / "results" / "theorem6" / "theorem6.md",
    ROOT / "results" / "theorem6" / "theorem6.json",
]


def test_no_issue_numbers_in_the_projects_text() -> None:
    """A reader of the project cannot open the tracker's numbers: the text says the reason."""
    bad = [
        f"{p.relative_to(ROOT)}:{n}: {line.strip()[:100]}"
        for p in _TEXT
        if p.is_file()
        for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), start=1)
        if _ISSUE.search(line)
    ]
    assert not bad, "issue numbers:\n" + "\n".join(bad)


def test_the_issue_number_pattern_finds_what_it_should() -> None:
    hits = ["search (issues #7, #17)", "review (issue #12) had", "front (issue 14):", "runs (#16): a", "#7's"]
    misses = ["Table 2 (19)", "claim 3 of Theorem 6", "color #1f77b4", "x[#] = 5", "Remark 7 front"]
    assert all(_ISSUE.search(h) for h in hits), [h for h in hits if not _ISSUE.search(h)]
    assert not any(_ISSUE.search(m) for m in misses), [m for m in misses if _ISSUE.search(m)]


#: the study modules a report may read through: the run-folder API and its readers (never the
#: modules that build cells or run them)
REPORT_READS = {"hovercraft_jax.study.run_folder", "hovercraft_jax.study.reading", "hovercraft_jax.study.folder_lock"}


def test_report_reads_run_folders_only() -> None:
    """The report renders what a run wrote: from the study layer it imports the run-folder API only."""
    bad = [
        f"{p.relative_to(ROOT)}:{line}: {target}"
        for m, p in MODULES.items()
        if _layer(m) == "report"
        for target, _, line in _imports(p)
        if target != "<external>" and _layer(_resolve(target)) == "study" and _resolve(target) not in REPORT_READS
    ]
    assert not bad, "the report imports more of the study layer than the run-folder API:\n" + "\n".join(bad)
    assert any(_layer(m) == "report" for m in MODULES)


#: a function a reader can follow at once; the Numba kernel (one nopython closure whose nested
#: functions Numba inlines and which takes flat scalars and arrays: no pytree reaches it) is exempt
MAX_FUNCTION_LINES = 100
MAX_PARAMETERS = 10
#: functions with more than MAX_PARAMETERS parameters may number at most this, each saying why
#: in its docstring with the words "more than ten parameters"
MAX_WIDE_FUNCTIONS = 3
NUMBA_KERNEL = ("hovercraft_jax.perf.numba_loop", "_loop_kernel")
#: a public name defined at top level in more than one module (outside ``cli``, whose modules
#: share a plug-in protocol, and the independent oracle) is a deliberate protocol, said in a
#: comment above each definition with these words; at most MAX_SHARED_NAMES such names
SHARED_NAME_MARK = "a shared name by design"
MAX_SHARED_NAMES = 3


def _parameter_count(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Positional, keyword-only, ``*args`` and ``**kwargs`` parameters, not ``self``/``cls``."""
    a = fn.args
    names = [x.arg for x in (*a.posonlyargs, *a.args)]
    n = len(names) + len(a.kwonlyargs) + (a.vararg is not None) + (a.kwarg is not None)
    return n - (bool(names) and names[0] in ("self", "cls"))


def _functions(source: str, module: str) -> list[tuple[str, int, int, str]]:
    """(qualified name, lines, parameters, docstring) of every function in ``source``; the Numba
    kernel's functions are left out."""
    out: list[tuple[str, int, int, str]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                name = f"{prefix}{child.name}"
                if (module, name.split(".")[0]) == NUMBA_KERNEL:
                    continue
                lines = child.end_lineno - child.lineno + 1
                out.append((name, lines, _parameter_count(child), ast.get_docstring(child) or ""))
                visit(child, f"{name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")

    visit(ast.parse(source), "")
    return out


@functools.cache
def _all_functions() -> list[tuple[str, str, int, int, str]]:
    return [(m, *f) for m, p in MODULES.items() for f in _functions(p.read_text(encoding="utf-8"), m)]


def test_functions_are_short() -> None:
    long = [f"{m}.{name}: {n} lines" for m, name, n, _, _ in _all_functions() if n > MAX_FUNCTION_LINES]
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines:\n" + "\n".join(long)


def test_few_functions_take_many_parameters_and_each_says_why() -> None:
    wide = [(f"{m}.{name}: {n} parameters", doc) for m, name, _, n, doc in _all_functions() if n > MAX_PARAMETERS]
    assert len(wide) <= MAX_WIDE_FUNCTIONS, "functions with more than 10 parameters:\n" + "\n".join(w for w, _ in wide)
    unexplained = [w for w, doc in wide if "more than ten parameters" not in " ".join(doc.split())]
    assert not unexplained, "say in the docstring why it takes more than ten parameters:\n" + "\n".join(unexplained)


def _shared_names(sources: dict[str, str]) -> dict[str, list[tuple[str, bool]]]:
    """Public top-level function and class names defined in two or more of ``sources`` (module:
    text), each with (module, whether a comment just above the definition says it is shared by
    design)."""
    where: dict[str, list[tuple[str, bool]]] = {}
    for mod, text in sources.items():
        lines = text.splitlines()
        for node in ast.parse(text).body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and not node.name.startswith(
                "_"
            ):
                first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                above = "\n".join(lines[max(0, first - 4) : first - 1])
                where.setdefault(node.name, []).append((mod, SHARED_NAME_MARK in above))
    return {k: v for k, v in where.items() if len(v) > 1}


def test_one_name_one_concept() -> None:
    sources = {
        m: p.read_text(encoding="utf-8")
        for m, p in MODULES.items()
        if _layer(m) != "cli" and m != "hovercraft_jax.oracle"
    }
    shared = _shared_names(sources)
    unmarked = {k: [m for m, ok in v if not ok] for k, v in shared.items() if not all(ok for _, ok in v)}
    assert not unmarked, (
        f"one name defined in several modules (rename, or mark a protocol {SHARED_NAME_MARK!r}): {unmarked}"
    )
    assert len(shared) <= MAX_SHARED_NAMES, f"more than {MAX_SHARED_NAMES} shared names: {sorted(shared)}"


def _moved_modules() -> set[str]:
    """The modules kept at an old path only to forward to the new one."""
    return {
        m
        for m, p in MODULES.items()
        if "moved_module(" in p.read_text(encoding="utf-8") and m != "hovercraft_jax.util.moved"
    }


def test_no_package_code_imports_a_moved_module() -> None:
    moved = _moved_modules()
    bad = [
        f"{p.relative_to(ROOT)}:{line}: {target}"
        for m, p in MODULES.items()
        for target, _, line in _imports(p)
        if _resolve(target) in moved and m not in moved
    ]
    assert not bad, "the package imports a moved module (import the new one):\n" + "\n".join(bad)
    assert "hovercraft_jax.study.paths" in moved


def test_the_size_rules_find_what_they_should() -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    head = "def long(a, b, c, d, e, f, g, h, i, *, j, k):\n    '''Doc.'''\n"
    src = f"{head}{body}\n\n\ndef short(self, a, *args, **kw):\n    pass\n"
    found = {name: (n, p) for name, n, p, _ in _functions(src, "m")}
    assert found["long"] == (MAX_FUNCTION_LINES + 2, 11) and found["short"] == (2, 3)
    assert _functions("def _loop_kernel(a):\n    def inner(b):\n        pass\n", NUMBA_KERNEL[0]) == []
    shared = _shared_names(
        {"a": "def f():\n    pass\n", "b": f"# {SHARED_NAME_MARK}\ndef f():\n    pass\n", "c": "def g(): pass"}
    )
    assert shared == {"f": [("a", False), ("b", True)]}
