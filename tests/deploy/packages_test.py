#!/usr/bin/python3
"""packages_test: deploy/packages.txt lists exactly the Debian packages the code uses (issue 18, part 5).

What "used" means, read from the repository's tracked files (git ls-files):
  - Python: every module imported (ast) by a .py file or a python script (shebang) that is neither the
    standard library nor the repository's own must map to a package of the list (PY_MODULES);
  - CMake: every find_package, pkg_check_modules and find_program must map to a package of the list (CMAKE,
    or a package that comes with the toolchain: CMAKE_BUILTIN);
  - tools and the rest: TOOLS says, per package, a pattern whose presence in the named files shows its use
    (a command a script runs, a compiler flag, a package path).
A listed package that nothing of this uses fails ("unused"), and so does a used one that is not listed
("missing"), a module or find that no table knows ("unknown": add it to the table with its package), a
malformed or repeated line. The test checks itself first on a synthetic tree.
"""
from __future__ import annotations

import ast
import re
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# Python module (top level) -> Debian package.
PY_MODULES = {
    "numpy": "python3-numpy", "scipy": "python3-scipy", "matplotlib": "python3-matplotlib",
    "markdown": "python3-markdown", "can": "python3-can", "canmatrix": "python3-canmatrix",
    "h5py": "python3-h5py",
}
# CMake find_package / pkg_check_modules module / find_program -> Debian package.
CMAKE = {
    "fastcdr": "libfastcdr-dev", "fastrtps": "libfastrtps-dev", "Eigen3": "libeigen3-dev", "Ceres": "libceres-dev",
    "SUNDIALS": "libsundials-dev", "GTest": "libgtest-dev", "benchmark": "libbenchmark-dev",
    "CLI11": "libcli11-dev", "nlohmann_json": "nlohmann-json3-dev", "spdlog": "libspdlog-dev",
    "tomlplusplus": "libtomlplusplus-dev", "PkgConfig": "pkg-config", "ipopt": "coinor-libipopt-dev",
    "matio": "libmatio-dev", "hdf5-serial": "libhdf5-dev", "hdf5": "libhdf5-dev", "HDF5": "libhdf5-dev",
    "fastddsgen": "fastddsgen", "clang++": "clang", "clang++-14": "clang",
}
CMAKE_BUILTIN = {"Threads"}  # the C library's (build-essential)
# package -> [(pattern, files glob)]: the package is used when the pattern is found in one of the files.
TOOLS = {
    "build-essential": [(r"\bproject\([^)]*\bCXX\b", "CMakeLists.txt")],
    "cmake": [(r"cmake_minimum_required", "CMakeLists.txt")],
    "ninja-build": [(r"-G Ninja", "deploy/hil")],
    "git": [(r"\bgit -C\b", "cmake/*.cmake")],
    "python3": [(r"/usr/bin/python3", "deploy/*")],
    "gnuplot-nox": [(r"\bgnuplot\b", "mpc/*.cpp")],
    "clang": [(r"CMAKE_CXX_COMPILER=clang\+\+", "deploy/hil")],  # the sanitizer builds (find_program too)
    "libclang-rt-14-dev": [(r"-fsanitize=fuzzer", "cmake/*.cmake"), (r"-fsanitize=fuzzer", "CMakeLists.txt")],
    # clang's OpenMP runtime: SUNDIALS's CMake config finds OpenMP for the C compiler, which the sanitizer
    # builds set to clang (without it they fail to configure).
    "libomp-dev": [(r"CMAKE_C_COMPILER=clang\b", "deploy/hil")],
    "can-utils": [(r"\b(candump|cansend|cangen)\b", "deploy/launcher/hil/*.py")],
    "kmod": [(r"^\s*(insmod|modprobe) ", "deploy/vcan-run")],
    "iproute2": [(r"\"ip\", \"(link|netns|tuntap|addr|route)\"", "deploy/launcher/hil/*.py")],
    "user-mode-linux": [(r"/usr/bin/linux\b", "deploy/vcan-run")],
    "openssl": [(r"^\s*openssl ", "deploy/security/make-pki")],
    "nftables": [(r"\"nft\"", "deploy/launcher/hil/*.py")],
    "fastdds-tools": [(r"\"fastdds\", \"shm\", \"clean\"", "deploy/launcher/hil/*.py")],
}
PYTHON_SHEBANG = re.compile(r"^#!.*python")
LINE = re.compile(r"^([a-z0-9][a-z0-9+.-]+)(\s+\[([a-z0-9 -]+)\])?$")


def read_list(path: Path) -> tuple[dict[str, list[str]], list[str]]:
    """{package: [architectures] or []}, and the problems of the file (malformed or repeated lines)."""
    packages, problems = {}, []
    for n, raw in enumerate(path.read_text().splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        m = LINE.match(line)
        if not m:
            problems.append(f"{path.name}:{n}: '{raw}' is neither a package name nor 'NAME [ARCH ...]'")
            continue
        if m.group(1) in packages:
            problems.append(f"{path.name}:{n}: {m.group(1)} listed twice")
        packages[m.group(1)] = m.group(3).split() if m.group(3) else []
    return packages, problems


def tracked_files(root: Path) -> list[Path]:
    r = subprocess.run(["git", "-C", str(root), "ls-files"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                       text=True)
    if r.returncode == 0 and r.stdout.strip():
        return [root / p for p in r.stdout.splitlines() if (root / p).is_file()]
    return [p for p in root.rglob("*") if p.is_file() and ".git" not in p.parts]  # not a git tree (self-test)


def python_files(files: list[Path]) -> list[Path]:
    out = []
    for f in files:
        if f.suffix == ".py":
            out.append(f)
        elif not f.suffix:
            try:
                with open(f, "rb") as fh:
                    first = fh.readline().decode(errors="replace")
            except OSError:
                continue
            if PYTHON_SHEBANG.match(first):
                out.append(f)
    return out


def imports(path: Path) -> set[str]:
    """Top-level names of every absolute import of a Python file (also those inside functions and try)."""
    tree = ast.parse(path.read_text(), str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def own_modules(files: list[Path]) -> set[str]:
    """Modules and packages of the repository itself (a .py file's stem, a directory with __init__.py)."""
    return {f.stem for f in files if f.suffix == ".py"} | {f.parent.name for f in files if f.name == "__init__.py"}


CMAKE_CALL = re.compile(r"\b(find_package|pkg_check_modules|find_program)\s*\(([^)]*)\)", re.S)
PKG_KEYWORDS = {"REQUIRED", "QUIET", "IMPORTED_TARGET", "GLOBAL", "NO_CMAKE_PATH", "NO_CMAKE_ENVIRONMENT_PATH"}


def cmake_finds(path: Path) -> set[str]:
    text = re.sub(r"#[^\n]*", "", path.read_text())
    found = set()
    for kind, args in CMAKE_CALL.findall(text):
        words = args.split()
        if not words:
            continue
        if kind == "find_package":
            found.add(words[0])
        elif kind == "pkg_check_modules":  # pkg_check_modules(PREFIX [REQUIRED] ... module...)
            found |= {re.split(r"[<>=]", w)[0] for w in words[1:] if w not in PKG_KEYWORDS}
        else:  # find_program(VAR name | NAMES name...)
            rest = words[1:]
            if rest and rest[0] == "NAMES":
                rest = rest[1:]
            found |= {w for w in rest if w.isupper() is False and not w.startswith("$")}
            found -= {"REQUIRED", "PATHS", "HINTS", "DOC"}
    return found


def check(root: Path) -> list[str]:
    """The problems of ROOT's deploy/packages.txt against ROOT's code (empty: all good)."""
    listed, problems = read_list(root / "deploy" / "packages.txt")
    files = tracked_files(root)
    used: dict[str, str] = {}  # package -> why
    local = own_modules(files) | {"__main__"}
    stdlib = set(sys.stdlib_module_names)
    for f in python_files(files):
        try:
            names = imports(f)
        except SyntaxError as e:
            problems.append(f"{f.relative_to(root)}: cannot parse: {e}")
            continue
        for name in sorted(names - stdlib - local):
            if name not in PY_MODULES:
                problems.append(f"{f.relative_to(root)}: imports '{name}', which the table PY_MODULES of "
                                f"tests/deploy/packages_test.py does not know: add it with its Debian package")
            else:
                used.setdefault(PY_MODULES[name], f"import {name} ({f.relative_to(root)})")
    for f in files:
        if f.name == "CMakeLists.txt" or f.suffix == ".cmake":
            for name in sorted(cmake_finds(f)):
                if name in CMAKE_BUILTIN:
                    continue
                if name not in CMAKE:
                    problems.append(f"{f.relative_to(root)}: finds '{name}', which the table CMAKE of "
                                    f"tests/deploy/packages_test.py does not know: add it with its Debian package")
                else:
                    used.setdefault(CMAKE[name], f"CMake {name} ({f.relative_to(root)})")
    for package, evidence in TOOLS.items():
        for pattern, glob in evidence:
            hits = [f for f in files if f.match(glob) and f.relative_to(root).match(glob)
                    and re.search(pattern, f.read_text(errors="replace"), re.M)]
            if hits:
                used.setdefault(package, f"'{pattern}' in {hits[0].relative_to(root)}")
                break
    for package, why in sorted(used.items()):
        if package not in listed:
            problems.append(f"missing: {package} is used ({why}) but not in deploy/packages.txt")
    for package in sorted(set(listed) - set(used)):
        problems.append(f"unused: {package} is in deploy/packages.txt but nothing uses it (no import, CMake find "
                        f"or tool of tests/deploy/packages_test.py's tables): remove it, or add its use to TOOLS")
    return problems


class SelfTest(unittest.TestCase):
    """The checker on a synthetic tree: each kind of mistake is found."""

    def tree(self, packages: str, files: dict[str, str]) -> list[str]:
        with tempfile.TemporaryDirectory() as d:
            root = Path(d)
            (root / "deploy").mkdir()
            (root / "deploy" / "packages.txt").write_text(packages)
            for name, text in files.items():
                (root / name).parent.mkdir(parents=True, exist_ok=True)
                (root / name).write_text(text)
            return check(root)

    def test_a_consistent_tree_passes(self):
        self.assertEqual(self.tree("python3-numpy\nlibeigen3-dev\nkmod [amd64 arm64]\n", {
            "tool.py": "import os\nimport numpy as np\nfrom mylib import x\n",
            "mylib.py": "", "CMakeLists.txt": "find_package(Eigen3 3.4 REQUIRED NO_MODULE)\nfind_package(Threads)\n",
            "deploy/vcan-run": "insmod can.ko\n"}), [])

    def test_missing_unused_unknown_and_malformed_are_found(self):
        problems = self.tree("python3-scipy\npython3-scipy\nNot A Package\n", {
            "a.py": "def f():\n    import numpy\n    import yaml\n",
            "script": "#!/usr/bin/python3\nimport markdown\n",
            "CMakeLists.txt": "pkg_check_modules(M REQUIRED IMPORTED_TARGET matio)\nfind_package(Foo)\n"})
        text = "\n".join(problems)
        for expected in ("python3-scipy listed twice", "'Not A Package'", "missing: python3-numpy",
                         "missing: python3-markdown", "missing: libmatio-dev", "imports 'yaml'", "finds 'Foo'",
                         "unused: python3-scipy"):
            self.assertIn(expected, text)


class RepositoryTest(unittest.TestCase):
    def test_packages_txt_is_what_the_code_uses(self):
        problems = check(ROOT)
        self.assertEqual(problems, [], "\n" + "\n".join(problems))

    def test_user_mode_linux_only_where_debian_has_it(self):
        listed, _ = read_list(ROOT / "deploy" / "packages.txt")
        self.assertEqual(listed.get("user-mode-linux"), ["amd64"])


if __name__ == "__main__":
    unittest.main()
