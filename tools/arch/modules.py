#!/usr/bin/env python3
"""The import graph of ttmr-core's modules, from their `use` lines and inline `crate::` paths
(docs/architecture.md).

Prints each module's imports, the cycles (strongly connected components of more than one module)
and imports through the crate root (`use crate::{...}` of a re-export); exits 1 if there is any.
    python3 tools/arch/modules.py [crates/ttmr-core/src]
"""
import re
import sys
from pathlib import Path

root = Path(sys.argv[1] if len(sys.argv) > 1 else "crates/ttmr-core/src")


def module_of(path: Path) -> str:
    rel = path.relative_to(root).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "mod":
        parts.pop()
    if parts == ["lib"]:
        return "lib"
    return parts[0]  # top-level module: a folder is one module


modules = {module_of(p) for p in root.rglob("*.rs")} - {"lib"}
# Names lib.rs re-exports, by the module that defines them (an import through the root still
# depends on that module).
reexports = {}
for module, names in re.findall(r"pub use (\w+)::\{([^}]*)\}", (root / "lib.rs").read_text()):
    for name in names.split(","):
        reexports[name.strip()] = module
edges = {m: set() for m in modules}
through_root = []
use_line = re.compile(r"^\s*(?:pub(?:\([a-z]+\))?\s+)?use\s+crate::([^;]+);", re.M)
for path in root.rglob("*.rs"):
    source = module_of(path)
    if source == "lib":
        continue
    text = path.read_text()
    # Only code before the unit tests: a test module may use anything.
    text = text.split("#[cfg(test)]")[0]
    for target in use_line.findall(text):
        target = target.strip()
        if target.startswith("{"):
            names = [n.strip().split("::")[0] for n in target.strip("{}").split(",")]
        else:
            names = [target.split("::")[0]]
        for name in names:
            if name in modules:
                if name != source:
                    edges[source].add(name)
            elif name:
                through_root.append(f"{path.relative_to(root)}: crate::{name}")
                if reexports.get(name, source) != source:
                    edges[source].add(reexports[name])
    # Paths written inline (`crate::scenario::locate_key(..)`, `crate::Simulation::new`).
    code = "\n".join(line.split("//")[0] for line in text.splitlines())
    code = use_line.sub("", code)
    for name in re.findall(r"\bcrate::(\w+)", code):
        if name in modules:
            if name != source:
                edges[source].add(name)
        else:
            through_root.append(f"{path.relative_to(root)}: crate::{name} (inline)")
            if reexports.get(name, source) != source:
                edges[source].add(reexports[name])

# Tarjan's strongly connected components.
index, low, on_stack, stack, sccs = {}, {}, set(), [], []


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
        sccs.append(component)


for m in sorted(modules):
    if m not in index:
        visit(m)
cycles = [sorted(c) for c in sccs if len(c) > 1]
mutual = sorted({tuple(sorted((a, b))) for a in edges for b in edges[a] if a in edges.get(b, ())})
for m in sorted(modules):
    print(f"{m:12} -> {', '.join(sorted(edges[m])) or '-'}")
print(f"modules: {len(modules)}, cycles (strongly connected groups): {len(cycles)} {cycles}")
print(f"pairs importing each other: {len(mutual)} {mutual}")
print(f"imports through lib.rs: {len(through_root)} {through_root}")
sys.exit(1 if cycles or through_root else 0)
