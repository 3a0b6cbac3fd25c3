"""The house: no import cycle between the project's modules, and a thin `main.rs`.

A module here is a Rust file; it depends on another when it names it by a `crate::` or
`super::` path (a `use` or a path in code). A cycle of such edges means two concepts that
cannot be read, tested or moved one without the other."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CRATES = ["msgs/src", "nodes/common/src", "sim_stub/src", "nodes/learner/src", "nodes/gym/src"]
PATH = re.compile(r"\b(crate|super)((?:::\w+)+)")
GROUP = re.compile(r"\b(crate|super)::\{([^;]*?)\}\s*;", re.S)


def module_files(src):
    """Each file's module path (`a::b`) within its crate; `main.rs` and `bin/` files are roots
    of their own binaries."""
    out = {}
    for f in src.rglob("*.rs"):
        rel = f.relative_to(src)
        parts = list(rel.with_suffix("").parts)
        if parts[0] == "bin" or parts in (["main"],):
            continue
        if parts[-1] in ("mod", "lib"):
            parts = parts[:-1]
        out["::".join(parts)] = f
    return out


def strip_comments(text):
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    return "\n".join(line.split("//")[0] for line in text.splitlines())


def referenced(module, text, modules):
    """The modules `text` (module `module`'s file) names."""
    here = module.split("::") if module else []
    names = []
    for base, group in GROUP.findall(text):
        for item in re.split(r",(?![^{]*\})", group):
            item = item.strip()
            if item:
                names.append((base, "::" + re.sub(r"\s+", "", item).split("{")[0].rstrip(":")))
    names += PATH.findall(text)
    out = set()
    for base, rest in names:
        segments = [s for s in rest.split("::") if s]
        prefix = [] if base == "crate" else here[:-1]
        while segments and segments[0] == "super":
            prefix, segments = prefix[:-1], segments[1:]
        path = prefix + segments
        # The longest prefix of the path that is a module file.
        for n in range(len(path), 0, -1):
            candidate = "::".join(path[:n])
            if candidate in modules:
                if candidate != module and not module.startswith(candidate + "::") \
                        and not candidate.startswith(module + "::" if module else "\0"):
                    out.add(candidate)
                break
    return out


def cycles(src):
    modules = module_files(src)
    graph = {m: referenced(m, strip_comments(f.read_text()), modules) for m, f in modules.items()}
    # Tarjan's strongly connected components.
    index, low, stack, on, found, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found, graph


def test_no_module_of_the_project_imports_one_that_imports_it_back():
    problems = []
    for crate in CRATES:
        found, _ = cycles(ROOT / crate)
        problems += [f"{crate}: {' <-> '.join(c)}" for c in found]
    assert not problems, "import cycles:\n" + "\n".join(problems)


def test_the_checker_sees_a_cycle(tmp_path):
    """Parent and child modules may name each other; siblings that do are a cycle."""
    src = tmp_path / "src"
    (src / "a").mkdir(parents=True)
    (src / "lib.rs").write_text("pub mod a;\npub mod b;\n")
    (src / "a" / "mod.rs").write_text("pub mod inner;\nuse crate::b::Thing;\n")
    (src / "a" / "inner.rs").write_text("use super::super::b;\n")
    (src / "b.rs").write_text("use crate::{\n    c::X,\n    a::inner::Y,\n};\n")
    (src / "c.rs").write_text("use crate::b; // crate::a::inner in a comment\n")
    found, graph = cycles(src)
    assert graph["a::inner"] == {"b"}
    assert graph["b"] == {"c", "a::inner"}
    assert graph["c"] == {"b"}
    assert sorted(map(tuple, found)) == [("a::inner", "b", "c")], found


def test_main_holds_the_arguments_and_the_dispatch_only():
    main = strip_comments((ROOT / "nodes/learner/src/main.rs").read_text())
    functions = re.findall(r"^\s*(?:pub(?:\(\w+\))? )?fn (\w+)", main, flags=re.M)
    assert functions == ["main"], functions
    assert len(main.splitlines()) < 300
