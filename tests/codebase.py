"""The code base as data: modules, their imports (function-level included), layers' line counts, reachability, circles.

Run ``python tests/codebase.py`` for the tables issue 26 asks for (lines per layer, modules reachable from each
script), ``--modules`` for the module table and ``--update-doc`` to rewrite it in docs/architecture.md;
``tests/test_layers.py`` uses it to refuse import circles and a stale module table.
"""

from __future__ import annotations

import ast
import sys
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mjdetumble", "envs")


def _files():
    out = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            if "__pycache__" in p.parts:
                continue
            parts = p.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = p
    return out


FILES = _files()


def _module_level(tree):
    """The statements that run when the module is imported: not inside functions, not under ``if TYPE_CHECKING``."""
    todo = list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            todo.extend(node.orelse)
            continue
        yield node
        todo.extend(ast.iter_child_nodes(node))


def _raw_imports(path: Path, lazy: bool = True):
    """(module named, imported names) of every import statement (``lazy``: at any depth; else at load time only)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in (ast.walk(tree) if lazy else _module_level(tree)):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, ()
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module, tuple(a.name for a in node.names)


@lru_cache(maxsize=None)
def imports(path: Path, lazy: bool = True) -> frozenset[str]:
    """The project modules that importing ``path`` can execute: each named module, its parent packages, and
    ``from m import x`` where x is itself a module (``lazy``: function-level imports included)."""
    found = set()
    for module, names in _raw_imports(path, lazy):
        candidates = [module] + [f"{module}.{n}" for n in names]
        for c in candidates:
            if c in FILES:
                parts = c.split(".")
                found.update(".".join(parts[:i]) for i in range(1, len(parts) + 1) if ".".join(parts[:i]) in FILES)
    return frozenset(found)


def graph(lazy: bool = True) -> dict[str, frozenset[str]]:
    """Module name -> the project modules it imports (importing a package runs its ``__init__`` first)."""
    g = {}
    for name, path in FILES.items():
        deps = set(imports(path, lazy))
        parts = name.split(".")
        deps.update(".".join(parts[:i]) for i in range(1, len(parts)) if ".".join(parts[:i]) in FILES)
        deps.discard(name)
        g[name] = frozenset(deps)
    return g


def reachable(path: Path, lazy: bool = True) -> set[str]:
    """The project modules running ``path`` (a script) can load (``lazy``: function-level imports included;
    else the ones it loads at start)."""
    g = graph(lazy)
    todo, seen = list(imports(path, lazy)), set()
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo.extend(g[m])
    return seen


def circles() -> list[list[str]]:
    """Strongly connected groups of more than one module (Tarjan), each sorted; package-to-submodule edges
    (a package's ``__init__`` importing its own modules) are not circles: a submodule needs its package loaded
    first, never the reverse."""
    g = {m: {d for d in deps if not m.startswith(d + ".")} for m, deps in graph().items()}
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def code_lines(path: Path) -> int:
    """Lines that hold code: not blank, not only a comment, not inside a docstring."""
    text = path.read_text()
    doc = set()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                doc.update(range(first.lineno, first.end_lineno + 1))
    return sum(1 for i, line in enumerate(text.splitlines(), 1)
               if line.strip() and not line.strip().startswith("#") and i not in doc)


def layer_lines() -> dict[str, tuple[int, int]]:
    """Layer -> (all lines, code lines)."""
    out = {}
    for folder in [*(f"mjdetumble/{d.name}" for d in sorted((ROOT / "mjdetumble").iterdir()) if d.is_dir()
                     and d.name != "__pycache__"), "envs", "scripts", "tests"]:
        files = [p for p in (ROOT / folder).rglob("*.py") if "__pycache__" not in p.parts]
        out[folder] = (sum(len(p.read_text().splitlines()) for p in files), sum(code_lines(p) for p in files))
    return out


def summary_line(path: Path) -> str:
    """The first line of a module's docstring ("" if it has none)."""
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


def module_table() -> str:
    """Every module of the package and the envs as Markdown rows: module, what it is (its docstring's first line)."""
    rows = ["| module | what it is |", "| --- | --- |"]
    for name, path in sorted(FILES.items()):
        rows.append(f"| `{name}` | {summary_line(path).replace('|', '/')} |")
    return "\n".join(rows) + "\n"


def main() -> None:
    rows = layer_lines()
    print("| layer | lines | code lines |\n| --- | ---: | ---: |")
    for k, (a, c) in rows.items():
        print(f"| {k} | {a} | {c} |")
    orch = [rows[k] for k in ("mjdetumble/studies", "mjdetumble/reproduce", "scripts")]
    print(f"| studies + reproduce + scripts | {sum(a for a, _ in orch)} | {sum(c for _, c in orch)} |")
    print("\n| script | modules reachable (lines) | loaded at start (lines) |\n| --- | ---: | ---: |")
    for s in sorted((ROOT / "scripts").glob("*.py")):
        cells = []
        for lazy in (True, False):
            r = reachable(s, lazy)
            cells.append(f"{len(r)} ({sum(len(FILES[m].read_text().splitlines()) for m in r)})")
        print(f"| {s.name} | {' | '.join(cells)} |")
    print("\ncircles:", circles() or "none")


def update_architecture_doc() -> Path:
    """Rewrite the module table of docs/architecture.md (between its ``<!-- modules -->`` markers)."""
    doc = ROOT / "docs" / "architecture.md"
    head, rest = doc.read_text().split("<!-- modules -->\n", 1)
    tail = rest.split("<!-- /modules -->", 1)[1]
    doc.write_text(head + "<!-- modules -->\n" + module_table() + "<!-- /modules -->" + tail)
    return doc


if __name__ == "__main__":
    if "--modules" in sys.argv:
        print(module_table(), end="")
    elif "--update-doc" in sys.argv:
        print(f"wrote {update_architecture_doc()}")
    else:
        main()
