"""The import graph of the bearingjax package: modules, levels, arrows, cycles.

    python experiments/import_graph.py [PACKAGE_DIR]      # default: ./bearingjax

Reads the source with ``ast`` (nothing is imported). An arrow ``a -> b`` is an import of ``b``
by ``a``; *top-level* arrows are those at module level, *deferred* ones sit inside a function
(optional extras, or a late import that breaks a cycle). The level of a module is 0 if it
imports no other bearingjax module at top level, else one more than the highest level it
imports. Cycles are searched among top-level arrows (Tarjan's strongly connected components).

It also counts the modules that spell a waviness component's name (``"inner_radial"`` as a
string literal, or the component's attribute ``.inner_radial``) outside the vocabulary in
``_waviness.py``: the modules a new waviness component has to touch. The numpy reference model
(``_reference.py``), an independent re-implementation by design, is listed apart.
"""

import ast
import sys
from collections import defaultdict
from pathlib import Path

COMPONENT = "inner_radial"


def module_name(path: Path, root: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def resolve(mod: str, is_pkg: bool, level: int, target: str | None) -> str:
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def graph(root: Path):
    mods = {}
    for p in sorted(root.rglob("*.py")):
        mods[module_name(p, root)] = p
    names = set(mods)
    top, deferred = defaultdict(set), defaultdict(set)
    spell = {}
    for mod, p in mods.items():
        tree = ast.parse(p.read_text())
        is_pkg = p.name == "__init__.py"
        parents = {}
        for node in ast.walk(tree):
            for child in ast.iter_child_nodes(node):
                parents[child] = node
        hits = 0
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and node.value == COMPONENT:
                hits += 1
            if isinstance(node, ast.Attribute) and node.attr == COMPONENT:
                hits += 1
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            targets = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = resolve(mod, is_pkg, node.level, node.module)
                else:
                    base = node.module or ""
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    targets.append(sub if sub in names else base)
            else:
                targets = [a.name for a in node.names]
            n, inside = node, False
            while n in parents:
                n = parents[n]
                if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    inside = True
                    break
            for t in targets:
                while t and t not in names:
                    t = t.rpartition(".")[0]
                if t and t != mod and t.startswith(root.name):
                    (deferred if inside else top)[mod].add(t)
        if hits:
            spell[mod] = hits
    return names, top, deferred, spell


def levels(names, top):
    memo = {}

    def lev(m, stack=()):
        if m in memo:
            return memo[m]
        if m in stack:
            return 0
        deps = [d for d in top.get(m, ()) if d in names]
        memo[m] = 0 if not deps else 1 + max(lev(d, stack + (m,)) for d in deps)
        return memo[m]

    return {m: lev(m) for m in names}


def cycles(names, top):
    """Strongly connected components with more than one module (package ``__init__`` re-exports
    of its own submodules excluded: importing a package runs its ``__init__`` first)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def edges(m):
        return [d for d in top.get(m, ()) if not d.startswith(m + ".")]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges(v):
            if w not in index:
                strong(w)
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

    for v in sorted(names):
        if v not in index:
            strong(v)
    return out


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    root = Path(argv[0] if argv else Path(__file__).resolve().parent.parent / "bearingjax")
    root = root.resolve()
    names, top, deferred, spell = graph(root)
    lv = levels(names, top)
    n_top = sum(len(v) for v in top.values())
    n_def = sum(len(v) for v in deferred.values())
    cyc = cycles(names, top)
    lines = [
        f"{root}: {len(names)} modules, {max(lv.values()) + 1} levels, {n_top} top-level "
        f"arrows, {n_def} deferred, {len(cyc)} cycles"
    ]
    for level in range(max(lv.values()) + 1):
        mods = sorted(m.removeprefix(root.name + ".") for m, v in lv.items() if v == level)
        lines.append(f"  level {level}: {', '.join(mods)}")
    for c in cyc:
        lines.append(f"  cycle: {' <-> '.join(c)}")
    touch = sorted(m for m in spell if not m.endswith("_reference") and not m.endswith("_waviness"))
    lines.append(
        f"modules spelling the component {COMPONENT!r} outside _waviness: {len(touch)} "
        f"({', '.join(m.removeprefix(root.name + '.') + f' x{spell[m]}' for m in touch)})"
        + (
            "; and the independent numpy reference"
            if any(m.endswith("_reference") for m in spell)
            else ""
        )
    )
    print("\n".join(lines))
    return {
        "modules": len(names),
        "levels": max(lv.values()) + 1,
        "arrows": n_top,
        "deferred": n_def,
        "cycles": cyc,
        "component_modules": touch,
    }


if __name__ == "__main__":
    main()
