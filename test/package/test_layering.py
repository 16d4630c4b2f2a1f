"""The package's layering, checked on its real import graph (grimp, which reads
every import statement, those inside functions too):

- the packages import only downward, in the order the data flows;
- there are no import cycles, between packages or between modules;
- rclpy and the ROS message packages are imported only by the ROS adapters and the demo,
  the application that starts nodes;
- the nodes' whole import closure holds neither the offline studies nor matplotlib;
- no function is longer or more complex than ruff.toml's limits (ruff's C901, PLR0912,
  PLR0915).
"""
import subprocess
import sys
from pathlib import Path

import pytest

import grimp  # noqa: E402 - a test dependency (requirements*.txt)

ROOT = Path(__file__).resolve().parents[2]
PKG = "robust_traj"
# top to bottom; a set holds siblings that must not import each other
LAYERS = [{"api", "apps"}, "ros", {"bags", "studies"}, "service", "verified", "simulation",
          "trajectory", "shaping", "planning", "bvp", "models", "measures", "native"]
ROS = ("rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "std_srvs",
       "sensor_msgs", "trajectory_msgs", "robust_traj_interfaces", "ament_index_python",
       "launch", "launch_ros")
ROS_USERS = (f"{PKG}.ros", f"{PKG}.apps.demo")
NODES = [f"{PKG}.ros.planner_node", f"{PKG}.ros.plant_node", f"{PKG}.ros.recorder_node"]
SIZE_RULES = "C901,PLR0912,PLR0915"  # complexity, branches, statements (ruff.toml)
BASE = (f"{PKG}.errors", f"{PKG}.status")  # below every layer, importing nothing of it


@pytest.fixture(scope="module")
def graph():
    return grimp.build_graph(PKG, include_external_packages=True)


def _layer(name):
    return {f"{PKG}.{n}" for n in name} if isinstance(name, set) else f"{PKG}.{name}"


def _explain(graph, deps) -> str:
    lines = []
    for dep in deps:
        for route in list(dep.routes)[:3]:
            chain = [*route.heads, *route.middle, *route.tails]
            lines.append(f"{dep.importer} -> {dep.imported}: "
                         + " -> ".join(sorted(str(m) for m in chain)))
    return "\n".join(lines)


def test_packages_import_only_downward(graph):
    layers = [_layer(n) for n in LAYERS]
    deps = graph.find_illegal_dependencies_for_layers(layers=layers)
    assert not deps, "upward or sideways imports:\n" + _explain(graph, deps)


def test_every_module_is_in_a_layer(graph):
    """Nothing sits outside the layers but the package itself and its base modules (the
    errors and the statuses), which import nothing of the package."""
    known = set()
    for n in LAYERS:
        known |= {n} if isinstance(n, str) else set(n)
    modules = {m for m in graph.modules if m.startswith(PKG + ".")}
    loose = {m for m in modules if m.split(".")[1] not in known} - set(BASE)
    assert not loose, loose
    for base in BASE:
        assert base in graph.modules, base
        imports = {m for m in graph.find_modules_directly_imported_by(base)
                   if m.startswith(PKG)}
        assert not imports, (base, imports)


def _cycles(edges: dict) -> list:
    """The strongly connected components with more than one member (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(comp)
    for v in list(edges):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles(graph):
    modules = sorted(m for m in graph.modules if m.startswith(PKG + "."))
    edges = {m: {i for i in graph.find_modules_directly_imported_by(m)
                 if i.startswith(PKG + ".")} for m in modules}
    assert not _cycles(edges), _cycles(edges)
    packages = {}
    for m, targets in edges.items():
        src = ".".join(m.split(".")[:2])
        packages.setdefault(src, set()).update(
            ".".join(t.split(".")[:2]) for t in targets if ".".join(t.split(".")[:2]) != src)
    assert not _cycles(packages), _cycles(packages)


def test_ros_is_imported_only_by_the_adapters_and_the_demo(graph):
    offenders = {}
    for ext in ROS:
        if ext not in graph.modules:
            continue
        users = {m for m in graph.find_modules_that_directly_import(ext)
                 if m.startswith(PKG) and not m.startswith(ROS_USERS)}
        if users:
            offenders[ext] = sorted(users)
    assert not offenders, offenders


@pytest.mark.parametrize("node", NODES)
def test_a_nodes_import_closure_has_no_studies_nor_matplotlib(graph, node):
    closure = graph.find_downstream_modules(node)
    bad = sorted(m for m in closure if m.startswith(f"{PKG}.studies") or m == "matplotlib")
    assert not bad, {m: graph.find_shortest_chain(node, m) for m in bad}


def test_the_bvp_engine_knows_no_optimal_control(graph):
    """bvp/ (the collocation engine) imports of the package only the native code and the
    errors: no models, planners, service or ROS."""
    allowed = (f"{PKG}.bvp", f"{PKG}.native", f"{PKG}.errors")
    bad = {m: sorted(i for i in graph.find_modules_directly_imported_by(m)
                     if i.startswith(PKG + ".") and not i.startswith(allowed))
           for m in graph.modules if m.startswith(f"{PKG}.bvp")}
    assert not any(bad.values()), bad


def test_no_two_modules_share_a_file_name():
    """A traceback or an editor tab names a module by its file: each is unique."""
    seen = {}
    for p in sorted((ROOT / PKG).rglob("*.py")):
        if p.name != "__init__.py":
            seen.setdefault(p.name, []).append(str(p.relative_to(ROOT)))
    assert not {k: v for k, v in seen.items() if len(v) > 1}


def test_no_function_is_too_long_or_too_complex():
    """ruff's complexity, branch and statement counts (thresholds in ruff.toml) find no
    function of the package over its limit."""
    run = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache",
                          "--select", SIZE_RULES, "--output-format", "concise", PKG],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
