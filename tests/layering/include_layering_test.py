#!/usr/bin/env python3
"""Include layering: a component's code includes only the components its CMake targets link.

The build writes its target graph to build/share/hil/targets.json (cmake/HilHelpers.cmake,
hil_write_target_graph: every target with its source directory, sources and direct link libraries). A
component is a top-level directory of the tree (idl, model, plant_sim, ...). Two checks:

1. Declared layering of the links: a target of component C links project targets of C itself or of a lower
   layer only (LAYERS below: idl <- model <- plant_sim, estimator, mpc, actuator_gw <- deploy). The four
   processes' components do not link one another.
2. Includes follow the links: every `#include "X/..."` in a target's sources, and in the headers of its own
   component they include (followed transitively), names X = its own component or the component of a project
   target in the transitive closure of its links. `tests/...` is never included outside tests/. Headers that
   no target's sources reach are checked against all the targets of their component together.
tests/ may include everything and is not checked.

Usage: include_layering_test.py build/share/hil/targets.json    (ctest: include_layering_test)
       include_layering_test.py --self-test                      (the checker on a small made-up tree)
"""
import json
import os
import re
import sys
import tempfile

LAYERS = {"idl": 0, "model": 1, "plant_sim": 2, "estimator": 2, "mpc": 2, "actuator_gw": 2, "deploy": 3}
UNCHECKED = {"tests"}
# Targets of the top-level CMakeLists.txt (hil_version: the generated version header) serve every component.
ROOT = "."
INCLUDE = re.compile(r'^\s*#\s*include\s*"([^"]+)"')
HEADER_EXT = (".hpp", ".h")
SOURCE_EXT = (".cpp", ".cc", ".cxx", ".hpp", ".h")


def component_of(path, root):
    rel = os.path.relpath(os.path.realpath(path), os.path.realpath(root))
    if rel.startswith(".."):
        return None
    return rel.split(os.sep)[0]


def includes_of(path):
    found = []
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            for number, line in enumerate(f, 1):
                m = INCLUDE.match(line)
                if m:
                    found.append((number, m.group(1)))
    except OSError:
        pass
    return found


def check(graph):
    root = graph["source_root"]
    targets = graph["targets"]
    comp = {}
    for name, t in targets.items():
        c = component_of(t["source_dir"], root)
        if c is not None:
            comp[name] = c
    components = set(LAYERS) | UNCHECKED
    violations = []

    def project_links(name):
        return [d for d in targets[name]["links"] if d in comp and d != name]

    closure_cache = {}

    def closure(name):
        if name in closure_cache:
            return closure_cache[name]
        seen, stack = set(), [name]
        while stack:
            for d in project_links(stack.pop()):
                if d not in seen:
                    seen.add(d)
                    stack.append(d)
        closure_cache[name] = seen
        return seen

    # 1. The declared layering of the links.
    for name, c in sorted(comp.items()):
        if c in UNCHECKED or c == ROOT:
            continue
        if c not in LAYERS:
            violations.append(f"target {name} lives in {c}/, which has no layer (add it to LAYERS in {__file__})")
            continue
        for d in project_links(name):
            cd = comp[d]
            if cd != c and cd != ROOT and (cd not in LAYERS or LAYERS[cd] >= LAYERS[c]):
                violations.append(f"target {name} ({c}, layer {LAYERS[c]}) links {d} ({cd}, layer "
                                  f"{LAYERS.get(cd, '?')}): a component links its own layer's targets or lower ones")

    # 2. Includes follow the links.
    def check_files(start_files, c, allowed, who):
        reached, queue = set(), list(start_files)
        while queue:
            path = queue.pop()
            if path in reached:
                continue
            reached.add(path)
            for number, inc in includes_of(path):
                first = inc.split("/")[0] if "/" in inc else None
                where = f"{os.path.relpath(path, root)}:{number}"
                if first is None:  # a file beside this one
                    beside = os.path.join(os.path.dirname(path), inc)
                    if os.path.isfile(beside):
                        queue.append(beside)
                    continue
                if first not in components:
                    continue  # not a component path (a system header in quotes, a generated file elsewhere)
                if first in UNCHECKED:
                    violations.append(f'{where}: {who} ({c}) includes "{inc}": test support stays in tests/')
                    continue
                if first != c and first not in allowed:
                    violations.append(f'{where}: {who} ({c}) includes "{inc}" but links no {first} target '
                                      f"(it links: {', '.join(sorted(allowed)) or 'nothing of the tree'})")
                    continue
                if first == c:
                    header = os.path.join(root, inc)
                    if os.path.isfile(header):
                        queue.append(header)
        return reached

    reached_by_component = {}
    allowed_by_component = {}
    for name, c in sorted(comp.items()):
        if c in UNCHECKED or c == ROOT:
            continue
        t = targets[name]
        allowed = {comp[d] for d in closure(name)}
        allowed_by_component.setdefault(c, set()).update(allowed)
        files = []
        for s in t["sources"]:
            p = s if os.path.isabs(s) else os.path.join(t["source_dir"], s)
            if os.path.isfile(p) and component_of(p, root) == c and p.endswith(SOURCE_EXT):
                files.append(os.path.normpath(p))
        reached_by_component.setdefault(c, set()).update(check_files(files, c, allowed, f"target {name}"))

    for c in sorted(allowed_by_component):
        base = os.path.join(root, c)
        for dirpath, _, names in os.walk(base):
            for n in sorted(names):
                p = os.path.normpath(os.path.join(dirpath, n))
                if n.endswith(HEADER_EXT) and p not in reached_by_component[c]:
                    check_files([p], c, allowed_by_component[c], f"header of {c}")
    return sorted(set(violations))


def self_test():
    """The checker finds a missing link, an include of tests/, and a link against the layering; passes a clean tree."""
    with tempfile.TemporaryDirectory() as root:
        def write(rel, text):
            p = os.path.join(root, rel)
            os.makedirs(os.path.dirname(p), exist_ok=True)
            with open(p, "w") as f:
                f.write(text)
        write("idl/a.hpp", "#pragma once\n")
        write("model/m.hpp", '#pragma once\n#include "idl/a.hpp"\n')
        write("model/m.cpp", '#include "model/m.hpp"\n')
        write("mpc/c.cpp", '#include "model/m.hpp"\n')
        write("tests/support/s.hpp", "#pragma once\n")

        def graph(mpc_links, mpc_extra="", model_links=("lib_idl",)):
            write("mpc/c.cpp", '#include "model/m.hpp"\n' + mpc_extra)
            return {"source_root": root, "binary_root": os.path.join(root, "build"), "targets": {
                "lib_idl": {"type": "INTERFACE_LIBRARY", "source_dir": os.path.join(root, "idl"), "sources": [], "links": []},
                "lib_model": {"type": "STATIC_LIBRARY", "source_dir": os.path.join(root, "model"), "sources": ["m.cpp"],
                              "links": list(model_links)},
                "mpc_exe": {"type": "EXECUTABLE", "source_dir": os.path.join(root, "mpc"), "sources": ["c.cpp"],
                            "links": list(mpc_links)}}}
        clean = check(graph(["lib_model", "Eigen3::Eigen"]))
        assert clean == [], clean
        missing = check(graph([]))
        assert len(missing) == 1 and 'includes "model/m.hpp" but links no model target' in missing[0], missing
        # model/m.hpp includes idl/a.hpp: without an idl link the header's include is reported at its own line.
        no_idl = check(graph(["lib_model"], model_links=()))
        assert any("model/m.hpp:2" in v and "links no idl target" in v for v in no_idl), no_idl
        test_support = check(graph(["lib_model"], '#include "tests/support/s.hpp"\n'))
        assert len(test_support) == 1 and "test support stays in tests/" in test_support[0], test_support
        upward = check(graph(["lib_model"], model_links=("lib_idl", "mpc_exe")))
        assert any("target lib_model (model, layer 1) links mpc_exe" in v for v in upward), upward
    print("self-test: the checker reports a missing link, an include of tests/ and an upward link; a clean tree passes")


def main(argv):
    if len(argv) == 2 and argv[1] == "--self-test":
        self_test()
        return 0
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        with open(argv[1], encoding="utf-8") as f:
            graph = json.load(f)
    except (OSError, ValueError) as e:
        print(f"include_layering_test: cannot read the target graph {argv[1]}: {e} (re-run cmake)", file=sys.stderr)
        return 2
    violations = check(graph)
    checked = sum(1 for t in graph["targets"].values()
                  if component_of(t["source_dir"], graph["source_root"]) not in (None, *UNCHECKED))
    for v in violations:
        print(v)
    if violations:
        print(f"{len(violations)} layering violation(s) in {checked} targets", file=sys.stderr)
        return 1
    print(f"include layering: {checked} targets of {', '.join(sorted(LAYERS))} include only what they link")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
