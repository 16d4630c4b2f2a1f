"""The ROS 2 install as the README tells it: a workspace laid out by the README's own
commands, and the packages that its `rosdep install --from-paths` and `colcon build
--base-paths` find there.  rosdep and colcon find packages with catkin_pkg, which stops
descending at the first package.xml: the repository root is the package robust_traj, so
robust_traj_interfaces/ inside it is found only when its folder is given as a path of its
own (otherwise rosdep fails with `Cannot locate rosdep definition for
[robust_traj_interfaces]`).  No ROS here: catkin_pkg only (and colcon when installed)."""
import ast
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package
from catkin_pkg.packages import find_packages

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
PACKAGES = {"robust_traj", "robust_traj_interfaces"}


def bash_blocks(text: str):
    """The README's ```bash blocks, continuation lines joined."""
    for m in re.finditer(r"^```bash\n(.*?)^```", text, re.M | re.S):
        yield m.group(1).replace("\\\n", " ")


def install_block() -> str:
    """The bash block of "### On a ROS 2 Jazzy install" that runs `rosdep install`."""
    text = README.read_text()
    m = re.search(r"^### On a ROS 2 Jazzy install\n(.*?)(?=^##)", text, re.M | re.S)
    assert m, "README: no section '### On a ROS 2 Jazzy install'"
    blocks = [b for b in bash_blocks(m.group(1)) if "rosdep install" in b]
    assert blocks, "README's install section has no `rosdep install` command"
    return blocks[0]


def commands(block: str):
    """(argv) of each command of a bash block: lines split at `&&` and `;`, comments
    dropped, leading VAR=value assignments dropped."""
    for line in block.splitlines():
        for part in re.split(r"&&|;", line):
            argv = shlex.split(part, comments=True)
            while argv and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*=\S*", argv[0]):
                argv = argv[1:]
            if argv:
                yield argv


def option_values(argv, option):
    """The values that follow ``option`` up to the next option."""
    assert option in argv, (option, argv)
    out = []
    for a in argv[argv.index(option) + 1:]:
        if a.startswith("-"):
            break
        out.append(a)
    return out


def copy_repository(dest: Path):
    """The repository's tracked files (as in a fresh clone) into ``dest``."""
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                           check=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = ROOT / rel
        if src.is_file():  # tracked but deleted in this work tree: not in a clone either
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def lay_out_workspace(block: str, home: Path):
    """Run the README block's `mkdir`, `cd` and `git clone` (the clone a copy of this
    repository) with ``home`` as ~; returns the directory and argv of each `rosdep
    install` and `colcon build` command, in order."""
    cwd, found = home, []

    def resolve(p):
        return (home / p[2:]) if p.startswith("~/") else home if p == "~" else cwd / p

    for argv in commands(block):
        if argv[0] == "mkdir":
            for p in argv[1:]:
                if not p.startswith("-"):
                    resolve(p).mkdir(parents=True, exist_ok=True)
        elif argv[0] == "cd":
            cwd = resolve(argv[1])
            assert cwd.is_dir(), f"README: cd {argv[1]} before it exists"
        elif argv[:2] == ["git", "clone"]:
            target = cwd / argv[-1]
            copy_repository(target)
        elif argv[:2] in (["rosdep", "install"], ["colcon", "build"]):
            found.append((cwd, argv))
    return found


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    home = tmp_path_factory.mktemp("home")
    found = lay_out_workspace(install_block(), home)
    kinds = [argv[0] for _, argv in found]
    assert "rosdep" in kinds and "colcon" in kinds, f"README install commands: {found}"
    return home, found


def discover(cwd: Path, paths):
    """{name: folder} of the packages catkin_pkg finds in ``paths`` (what rosdep's
    --from-paths and colcon's --base-paths search), relative to ``cwd``."""
    out = {}
    for p in paths:
        base = cwd / p
        assert base.is_dir(), f"{p} is not a folder of the workspace"
        for rel, pkg in find_packages(str(base)).items():
            out[pkg.name] = (base / rel).resolve()
    return out


def test_readme_rosdep_and_colcon_paths_find_both_packages(workspace):
    """Each `rosdep install --from-paths` and `colcon build --base-paths` of the README
    finds robust_traj and robust_traj_interfaces, so that `--ignore-src` skips the
    interface package instead of looking it up as a rosdep key, and colcon builds it."""
    home, found = workspace
    for cwd, argv in found:
        option = "--from-paths" if argv[0] == "rosdep" else "--base-paths"
        names = discover(cwd, option_values(argv, option))
        assert set(names) == PACKAGES, (" ".join(argv), names)
        assert names["robust_traj"] == (home / "ws/src/robust_traj").resolve()
        # rosdep's --ignore-src: every dependency on a package of the repository must be
        # a package found in the paths, else "Cannot locate rosdep definition"
        local = {parse_package(str(f)).name for f in
                 (names["robust_traj"]).rglob("package.xml")}
        for name, folder in names.items():
            pkg = parse_package(str(folder / "package.xml"))
            deps = {d.name for d in pkg.build_depends + pkg.exec_depends
                    + pkg.buildtool_depends + pkg.test_depends}
            assert deps & local <= set(names), (name, deps & local)


def test_plain_src_path_finds_only_the_root_package(workspace):
    """Why both paths are needed: catkin_pkg does not descend into a package, so the
    usual `--from-paths src` finds robust_traj alone, and robust_traj's exec_depend on
    robust_traj_interfaces is then an unknown rosdep key."""
    home, _ = workspace
    names = discover(home / "ws", ["src"])
    assert set(names) == {"robust_traj"}
    root = parse_package(str(names["robust_traj"] / "package.xml"))
    assert "robust_traj_interfaces" in {d.name for d in root.exec_depends}


def test_colcon_finds_the_readme_packages(workspace):
    """colcon's own discovery (`colcon list --base-paths ...`), where colcon is installed
    (the ROS venv), agrees."""
    colcon = Path(sys.executable).parent / "colcon"
    if not colcon.exists():
        pytest.skip("colcon is not installed in this Python (the ROS venv has it)")
    _, found = workspace
    for cwd, argv in found:
        if argv[0] != "colcon":
            continue
        env = dict(os.environ, COLCON_LOG_PATH=os.devnull)
        p = subprocess.run([str(colcon), "list", "--names-only", "--base-paths",
                            *option_values(argv, "--base-paths")], cwd=cwd, env=env,
                           capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr
        assert set(p.stdout.split()) == PACKAGES, p.stdout + p.stderr


# pip name (setup.py) -> rosdep key (rosdistro's rosdep/base.yaml, python.yaml)
ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "PyYAML": "python3-yaml",
               "matplotlib": "python3-matplotlib", "casadi": "casadi-pip",
               "rosbags": "python3-rosbags-pip"}
NO_ROSDEP_KEY = {"setuptools",      # ament_python's own build tool, on every ROS install
                 "threadpoolctl"}   # optional, no rosdep key: pip extra `blas`


def setup_requirements():
    """install_requires and extras_require of setup.py (literals in its setup() call)."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call)
                and getattr(n.func, "id", None) == "setup")
    kw = {k.arg: ast.literal_eval(k.value) for k in call.keywords
          if k.arg in ("install_requires", "extras_require")}
    names = set(kw.get("install_requires", []))
    for reqs in kw.get("extras_require", {}).values():
        names |= set(reqs)
    return {re.split(r"[<>=!~\[; ]", n)[0] for n in names}


def test_every_python_dependency_has_its_rosdep_key():
    """package.xml declares every package of setup.py (required or extra) by its rosdep
    key, so that rosdep installs all that the commands use (casadi and rosbags with
    pip)."""
    pkg = parse_package(str(ROOT / "package.xml"))
    declared = {d.name for d in pkg.exec_depends}
    reqs = setup_requirements()
    assert {"numpy", "scipy", "casadi", "PyYAML", "rosbags", "matplotlib"} <= reqs
    unknown = reqs - set(ROSDEP_KEYS) - NO_ROSDEP_KEY
    assert not unknown, f"setup.py requirements without a known rosdep key: {unknown}"
    missing = {ROSDEP_KEYS[r] for r in reqs if r in ROSDEP_KEYS} - declared
    assert not missing, f"package.xml lacks exec_depend {sorted(missing)}"


def test_every_readme_rosdep_and_colcon_command_gives_both_paths(workspace):
    """The README's other forms of the commands (`PIP_BREAK_SYSTEM_PACKAGES=1 rosdep
    install ...` without a venv) give the same paths as the walkthrough's, which find
    both packages (above)."""
    _, found = workspace
    text = README.read_text().replace("\\\n", " ")
    for tool, option in (("rosdep install", "--from-paths"), ("colcon build", "--base-paths")):
        want = {tuple(option_values(argv, option)) for _, argv in found
                if " ".join(argv[:2]) == tool}
        assert len(want) == 1, (tool, want)
        uses = [c for c in re.findall(rf"{tool}[^`\n]*", text) if option in c]
        assert uses, tool
        for use in uses:
            assert {tuple(option_values(shlex.split(use, comments=True), option))} == want, use
