"""The module graph of each library crate, from its `crate::` and `super::` paths, and a check that
it has no circle.

    python3 tools/module-graph.py            # prints the graph as ARCHITECTURE.md holds it
    python3 tools/module-graph.py --check    # exits 1 on a circle or when ARCHITECTURE.md's
                                             # graph is not this one; prints the counts
    python3 tools/module-graph.py --write    # puts it into ARCHITECTURE.md between its markers
    python3 tools/module-graph.py --self-test  # the check finds the circles of small crates

A node is a file module: `src/a.rs` or `src/a/mod.rs` is `a`, `src/a/b.rs` is `a::b`. An edge
`a -> b` is a path in `a`'s code (its test module aside) that names `crate::b`, `crate::b::...`,
`super::b` (from a child), or an item the crate root re-exports from `b`. A module and its own
children are one line of descent, not a circle: a child naming its parent (`super::X`) is no edge,
and neither is a parent naming its child. Circles are looked for among every crate's modules.
"""

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CRATES = ["policy-core", "sim-host", "trainer-host", "firmware-demo", "ros2", "firmware-demo/m7"]
BEGIN, END = "<!-- module graph: tools/module-graph.py -->", "<!-- end of module graph -->"
# Comments and strings in one left-to-right pass (a `//` inside a string is not a comment, and a
# string may span lines); char literals too, so `'"'` opens nothing.
BLANK = re.compile(r'//[^\n]*|/\*.*?\*/|r(#*)".*?"\1|"(?:\\.|[^"\\])*"|\'(?:\\.|[^\'\\])\'', re.S)
TEST_MODULE = re.compile(r"#\[cfg\(test\)\]\s*(?:#\[[^\]]*\]\s*)*mod \w+\s*([{;])")
IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def module_of(src, path):
    parts = list(path.relative_to(src).with_suffix("").parts)
    if parts[-1] == "mod":
        parts.pop()
    return "::".join(parts)


def library_files(src):
    """The library's file modules, by name: those `mod` declarations reach from `lib.rs` (a
    binary's modules, such as `trainer-host/src/cli.rs`, are not the library's)."""
    files, todo = {"lib": src / "lib.rs"}, ["lib"]
    while todo:
        name = todo.pop()
        path = files[name]
        folder = src if name == "lib" else (
            path.parent if path.name == "mod.rs" else path.with_suffix(""))
        for child in re.findall(r"\bmod (\w+)\s*;", code(path)):
            for candidate in (folder / f"{child}.rs", folder / child / "mod.rs"):
                if candidate.exists():
                    full = child if name == "lib" else f"{name}::{child}"
                    files[full] = candidate
                    todo.append(full)
                    break
    return files


def code(path):
    """The file's code without comments, string contents and `#[cfg(test)]` modules: a test
    module is a child that nothing names, so it cannot close a circle."""
    text = BLANK.sub(lambda m: '""' if m.group(0)[:1] in "r\"'" else " ", path.read_text())
    while (m := TEST_MODULE.search(text)):
        if m.group(1) == ";":  # a test module in a file of its own: not the library's
            text = text[:m.start()] + text[m.end():]
            continue
        depth, j = 0, m.end() - 1
        while True:
            depth += {"{": 1, "}": -1}.get(text[j], 0)
            if depth == 0:
                break
            j += 1
        text = text[:m.start()] + text[j + 1:]
    return text


def path_heads(text, prefix):
    """Each path after `prefix::` in `text`, as the list of its segments, groups expanded:
    `crate::{a, b::{c, d}}` gives [a], [b, c], [b, d]."""
    out = []
    for m in re.finditer(rf"\b{prefix}::", text):
        out.extend(expand(text, m.end()))
    return out


def expand(text, i):
    segments = []
    while True:
        if text.startswith("{", i):
            depth, j = 0, i
            while True:
                depth += {"{": 1, "}": -1}.get(text[j], 0)
                if depth == 0:
                    break
                j += 1
            inner, items, depth, start = text[i + 1:j], [], 0, 0
            for k, ch in enumerate(inner + ","):
                depth += {"{": 1, "}": -1}.get(ch, 0)
                if ch == "," and depth == 0:
                    item = inner[start:k].strip()
                    start = k + 1
                    if item:
                        items.extend(segments + rest for rest in expand(item, 0) or [[]])
            return items
        m = IDENT.match(text, i)
        if not m:
            return [segments] if segments else []
        segments.append(m.group(0))
        i = m.end()
        if not text.startswith("::", i):
            return [segments]
        i += 2


def crate_graph(crate):
    src = ROOT / crate / "src"  # ROOT / an absolute path is that path (the self-test's crates)
    files = library_files(src)
    modules = set(files) - {"lib"}
    # What the crate root re-exports: `pub use a::{X, b::Y}` makes `crate::X` a path into `a`.
    # `use` in the root, public or not (`crate::Y` reaches it either way), `self::` dropped;
    # `Y as Z` exports Z. A glob (`a::*`) is not followed: no name of it is known here.
    reexports = {}
    root = code(files["lib"])
    for m in re.finditer(r"\buse ([^;]+);", root):
        body = re.sub(r"\bself::", "", m.group(1))
        body = re.sub(r"\b(\w+) as (\w+)", lambda a: a.group(2) + "@" + a.group(1), body)
        for segs in expand("crate::" + body, len("crate::")):
            if segs and segs[0] in modules:
                reexports[segs[-1].split("@")[0]] = segs[0]

    def resolve(segs):
        """The longest module that `segs` (a path from the crate root) names."""
        for n in range(len(segs), 0, -1):
            name = "::".join(segs[:n])
            if name in modules:
                return name
        return reexports.get(segs[0]) if segs else None

    edges = set()
    for name, path in files.items():
        if name == "lib":
            continue
        text = code(path)
        targets = [resolve(s) for s in path_heads(text, "crate")]
        parent = name.split("::")[:-1]
        for segs in path_heads(text, "super"):
            while segs and segs[0] == "super":
                segs = segs[1:]
                parent = parent[:-1]
            targets.append(resolve(parent + segs))
            parent = name.split("::")[:-1]
        for target in targets:
            if not target or target == name:
                continue
            if target.startswith(name + "::") or name.startswith(target + "::"):
                continue  # one line of descent
            edges.add((name, target))
    return sorted(modules), sorted(edges)


def levels(modules, edges):
    """The graphs the circle check reads: the crate's top-level modules (a module stands for
    itself and its descendants), and each folder module's children among themselves."""
    out = {}
    parents = {""} | {m.rsplit("::", 1)[0] for m in modules if "::" in m}
    for parent in sorted(parents):
        depth = 0 if not parent else parent.count("::") + 1
        under = [m for m in modules if not parent or m.startswith(parent + "::")]

        def node(m):
            return "::".join(m.split("::")[:depth + 1])

        nodes = sorted({node(m) for m in under})
        level_edges = sorted({(node(a), node(b)) for a, b in edges
                              if a in under and b in under and node(a) != node(b)})
        out[parent] = (nodes, level_edges)
    return out


def circles(modules, edges):
    """Every strongly connected component of more than one module (Tarjan)."""
    succ = {m: [b for a, b in edges if a == m] for m in modules}
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in succ[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for m in modules:
        if m not in index:
            visit(m)
    return out


def render(graphs):
    lines = [BEGIN, "Each module and the modules of its crate it names (`a`: `b` is `a -> b`; a "
             "folder module's line counts its children's names), generated by "
             "`python3 tools/module-graph.py`; `--check` (a CI step) fails on a circle, at any "
             "level, or when this list is stale.", ""]
    for crate, (modules, edges) in graphs.items():
        for parent, (nodes, level_edges) in levels(modules, edges).items():
            if parent:
                lines.append(f"  - in `{parent}`: " + "; ".join(
                    f"`{n.rsplit('::', 1)[1]}`"
                    + (" -> " + ", ".join(f"`{b.rsplit('::', 1)[1]}`"
                                          for a, b in level_edges if a == n)
                       if any(a == n for a, _ in level_edges) else "")
                    for n in nodes))
                continue
            lines.append(f"- `{crate}`:")
            for n in nodes:
                out = [b for a, b in level_edges if a == n]
                lines.append(f"  - `{n}`" + (" -> " + ", ".join(f"`{b}`" for b in out)
                                              if out else ""))
    lines.append(END)
    return "\n".join(lines)


def self_test():
    """Small crates with and without circles, in a temporary folder: the check must tell them
    apart (grouped paths, re-exports, `super::`, test modules, a circle through a child)."""
    import tempfile
    cases = {
        "siblings": ({"lib.rs": "mod a; mod b;", "a.rs": "use crate::{b::X};",
                      "b.rs": "fn f() { crate::a::g() }"}, True),
        "through a re-export": ({"lib.rs": "pub mod a; pub mod b; pub use a::Y;",
                                 "a.rs": "use crate::b::X;", "b.rs": "use crate::Y;"}, True),
        "through a child": ({"lib.rs": "mod a; mod b;", "a.rs": "pub mod c;",
                             "a/c.rs": "use crate::b::X;", "b.rs": "use crate::a::Z;"}, True),
        "among children": ({"lib.rs": "mod a;", "a/mod.rs": "mod c; mod d;",
                            "a/c.rs": "use super::d::X;", "a/d.rs": "use super::c::Y;"}, True),
        "parent and child": ({"lib.rs": "mod a;", "a.rs": "mod c; use c::X;",
                              "a/c.rs": "use super::Y;"}, False),
        "only in tests": ({"lib.rs": "mod a; mod b;", "a.rs": "use crate::b::X;",
                           "b.rs": "#[cfg(test)]\nmod tests { use crate::a::Y; }"}, False),
        "after a string over two lines": ({"lib.rs": "mod a; mod b;",
                                            "a.rs": "const S: &str = \"x\\\n y\";\nuse crate::b::X;",
                                            "b.rs": "use crate::a::Y;"}, True),
        "through a renamed re-export": ({"lib.rs": "pub mod a; pub mod b; pub use self::a::{Y as Z};",
                                         "a.rs": "use crate::b::X;", "b.rs": "use crate::Z;"},
                                        True),
        "only in comments": ({"lib.rs": "mod a; mod b;", "a.rs": "use crate::b::X;",
                              "b.rs": "/// [`crate::a::Y`]\nconst S: &str = \"crate::a\";"},
                             False),
    }
    wrong = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name, (files, circle) in cases.items():
            crate = Path(tmp) / name.replace(" ", "-")
            for rel, text in files.items():
                (crate / "src" / rel).parent.mkdir(parents=True, exist_ok=True)
                (crate / "src" / rel).write_text(text)
            found = any(circles(*level) for level in levels(*crate_graph(crate)).values())
            if found != circle:
                wrong += 1
                print(f"self-test {name!r}: circle {'missed' if circle else 'seen where none is'}")
    print(f"{len(cases)} self-test crates, {wrong} wrong")
    return 1 if wrong else 0


def main():
    if "--self-test" in sys.argv:
        return self_test()
    graphs = {c: crate_graph(c) for c in CRATES}
    text = render(graphs)
    arch_path = ROOT / "ARCHITECTURE.md"
    if "--write" in sys.argv:
        arch = arch_path.read_text()
        start, end = arch.find(BEGIN), arch.find(END)
        if start < 0 or end < 0:
            print("ARCHITECTURE.md has no module graph markers to write between")
            return 1
        arch_path.write_text(arch[:start] + text + arch[end + len(END):])
        return 0
    if "--check" not in sys.argv:
        print(text)
        return 0
    errors = [f"{crate}: import circle among {', '.join(c)}"
              for crate, g in graphs.items()
              for level in levels(*g).values() for c in circles(*level)]
    arch = arch_path.read_text()
    start, end = arch.find(BEGIN), arch.find(END)
    if start < 0 or end < 0:
        errors.append("ARCHITECTURE.md has no module graph between its markers")
    elif arch[start:end + len(END)] != text:
        errors.append("ARCHITECTURE.md's module graph is stale: "
                      "python3 tools/module-graph.py --write")
    for e in errors:
        print(e)
    n_modules = sum(len(m) for m, _ in graphs.values())
    n_edges = sum(len(e) for _, e in graphs.values())
    print(f"{len(graphs)} crates, {n_modules} modules, {n_edges} edges, {len(errors)} wrong")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
