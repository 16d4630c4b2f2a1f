"""Shared fixtures.  Every ROS process a test may start stays on this machine."""
import ast
import importlib.util
import inspect
import os
import sys
import textwrap
from functools import lru_cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TEST_DIR = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


# ------------------------------------------------------------------ the `ros` marker
# A test needs ROS (rclpy, the message packages, the built robust_traj_interfaces, or the
# nodes as processes through ros_support) when
#   * its module imports them at top level, directly or through this repository's own
#     modules (robust_traj.ros.convert imports the messages, for instance), or
#   * its function imports them, or calls a function or class of a test module that does
#     (LiveRun, RosSystem), or
#   * a fixture it uses does (ros_system, test_bags' live).
# Such tests get the `ros` marker here (a test can also be marked by hand, e.g. one that
# only starts a ROS program by name), so that a Python without ROS runs the rest with
# -m "not ros" (make test-compat).  There, a module that imports ROS at top level is not
# imported: it is collected as one item marked `ros` that fails if it is run, so it is
# deselected, never silently skipped.
ROS_MODULES = frozenset({
    "rclpy", "rosidl_runtime_py", "rosidl_parser", "rosbag2_py", "ament_index_python",
    "launch", "launch_ros", "builtin_interfaces", "std_msgs", "std_srvs", "sensor_msgs",
    "trajectory_msgs", "geometry_msgs", "rcl_interfaces", "robust_traj_interfaces",
    "ros_support"})


def _ros_available() -> bool:
    return importlib.util.find_spec("rclpy") is not None


def _repo_module_file(name: str):
    """The file of this repository's module ``name`` (robust_traj..., a test helper)."""
    parts = name.split(".")
    for base in (ROOT, TEST_DIR):
        p = base.joinpath(*parts)
        for f in (p.with_suffix(".py"), p / "__init__.py"):
            if f.is_file():
                return f
    return None


def _imported_names(node: ast.AST, package: str):
    """Absolute names of the modules an import statement loads (for ``from X import y``
    also X.y, which may be a submodule)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if node.level:  # relative: resolved against the importing module's package
        base = package.split(".")[: len(package.split(".")) - node.level + 1]
        mod = ".".join(base + ([node.module] if node.module else []))
    else:
        mod = node.module or ""
    return [mod] + [f"{mod}.{a.name}" for a in node.names if a.name != "*"]


def _guards_import_error(handlers) -> bool:
    names = set()
    for h in handlers:
        for n in ast.walk(h.type) if h.type is not None else [ast.Name("BaseException")]:
            if isinstance(n, ast.Name):
                names.add(n.id)
    return bool(names & {"ImportError", "ModuleNotFoundError", "Exception", "BaseException"})


def _top_level_imports(tree: ast.Module):
    """Import statements that run when the module is imported (not inside functions, not
    inside a ``try`` that catches ImportError)."""
    out, todo = [], list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            out.append(node)
        elif isinstance(node, ast.Try) and _guards_import_error(node.handlers):
            todo.extend(node.orelse + node.finalbody)
        elif isinstance(node, (ast.Try, ast.If, ast.With, ast.ClassDef)):
            for field in ("body", "orelse", "finalbody", "handlers"):
                todo.extend(getattr(node, field, []))
        elif isinstance(node, ast.ExceptHandler):
            todo.extend(node.body)
    return out


def _names_need_ros(names) -> bool:
    return any(n.split(".")[0] in ROS_MODULES or _module_needs_ros(n) for n in names if n)


_MODULE_NEEDS_ROS: dict = {}


def _module_needs_ros(name: str) -> bool:
    """Whether importing this repository's module ``name`` imports ROS (its package
    ``__init__`` files included); False for modules outside the repository."""
    if name not in _MODULE_NEEDS_ROS:
        parts = name.split(".")
        files = [(_repo_module_file(".".join(parts[:k])), ".".join(parts[:k]))
                 for k in range(1, len(parts) + 1)]
        _MODULE_NEEDS_ROS[name] = False  # an import cycle adds nothing
        _MODULE_NEEDS_ROS[name] = files[-1][0] is not None and any(
            f is not None and _file_needs_ros(f, mod) for f, mod in files)
    return _MODULE_NEEDS_ROS[name]


@lru_cache(maxsize=None)
def _file_needs_ros(path: Path, modname: str) -> bool:
    package = modname if path.name == "__init__.py" else modname.rpartition(".")[0]
    tree = ast.parse(path.read_text(), str(path))
    return any(_names_need_ros(_imported_names(n, package))
               for n in _top_level_imports(tree))


_OBJECT_NEEDS_ROS: dict = {}


def _object_needs_ros(obj) -> bool:
    """Whether a test function, fixture or test-side helper imports ROS anywhere in its
    body, or uses (by name) a function or class of the test directory that does."""
    obj = inspect.unwrap(obj)
    if obj not in _OBJECT_NEEDS_ROS:
        _OBJECT_NEEDS_ROS[obj] = False  # recursion adds nothing
        _OBJECT_NEEDS_ROS[obj] = _body_needs_ros(obj)
    return _OBJECT_NEEDS_ROS[obj]


def _body_needs_ros(obj) -> bool:
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(obj)))
    except (OSError, TypeError, SyntaxError):
        return False
    module = inspect.getmodule(obj)
    package = getattr(module, "__package__", "") or ""
    scope = vars(module) if module is not None else {}
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            if _names_need_ros(_imported_names(node, package)):
                return True
        elif isinstance(node, ast.Name) and node.id in scope:
            ref = scope[node.id]
            if (inspect.isfunction(ref) or inspect.isclass(ref)) and ref is not obj:
                try:
                    f = Path(inspect.getsourcefile(ref)).resolve()
                except (OSError, TypeError):
                    continue
                if f.parent == TEST_DIR and _object_needs_ros(ref):
                    return True
    return False


def _module_name(path: Path) -> str:
    return path.stem if path.parent == TEST_DIR else \
        ".".join(path.relative_to(ROOT).with_suffix("").parts)


class _NeedsRos(pytest.Item):
    """Stands for a test module that imports ROS at top level, in a Python without ROS."""

    def runtest(self):
        raise RuntimeError(f"{self.path.name} imports ROS (rclpy, messages or "
                           f"robust_traj_interfaces) at top level, and rclpy is not "
                           f"importable here: run it in the ROS venv (make test)")

    def reportinfo(self):
        return self.path, 0, f"{self.path.name}: needs ROS"


class _RosModule(pytest.Module):
    def collect(self):
        if _ros_available():
            return super().collect()
        return [_NeedsRos.from_parent(self, name="needs_ros")]


def pytest_pycollect_makemodule(module_path, parent):
    path = Path(module_path).resolve()
    if path.is_file() and _file_needs_ros(path, _module_name(path)):
        return _RosModule.from_parent(parent, path=path)
    return None


def _item_needs_ros(item) -> bool:
    if isinstance(item, _NeedsRos):
        return True
    path = Path(item.path).resolve()
    if _file_needs_ros(path, _module_name(path)):
        return True
    fn = getattr(item, "function", None)
    if fn is not None and _object_needs_ros(fn):
        return True
    info = getattr(item, "_fixtureinfo", None)
    for defs in (info.name2fixturedefs.values() if info is not None else ()):
        for d in defs:
            if _object_needs_ros(d.func):
                return True
    return False


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.get_closest_marker("ros") is None and _item_needs_ros(item):
            item.add_marker(pytest.mark.ros)


@pytest.fixture(scope="session")
def planner():
    from robust_traj.planning.planner import Planner
    return Planner()


class RosSystem:
    """planner_node and plant_node as separate processes, and a client node here."""

    def __init__(self, tmp: Path):
        import rclpy
        from rclpy.node import Node
        from trajectory_msgs.msg import JointTrajectory

        from robust_traj_interfaces.msg import MoveSummary, Plan
        from robust_traj_interfaces.srv import PlanMotion

        from ros_support import NodeProcess, pick_domain_id, ros_env

        self.domain_id = pick_domain_id()
        os.environ["ROS_DOMAIN_ID"] = str(self.domain_id)  # read by rclpy.init()
        env = ros_env(self.domain_id)
        cfg = ROOT / "config"
        self.planner = NodeProcess("planner_node", ["--params-file", str(cfg / "planner.yaml")],
                                   env, tmp / "planner.log")
        # the simulated crane has L1 + 20 % (config/plant.yaml); as fast as it can
        self.plant = NodeProcess("plant_node", ["--params-file", str(cfg / "plant.yaml"),
                                                "-p", "rate_factor:=0.0"],
                                 env, tmp / "plant.log")
        rclpy.init()
        self.node = Node("test_client")
        from robust_traj.ros.qos import LATCHED_QOS, SERVICE_QOS, STREAM_QOS
        self.client = self.node.create_client(PlanMotion, "plan_motion", qos_profile=SERVICE_QOS)
        self.trajectory_pub = self.node.create_publisher(JointTrajectory, "trajectory", 10)
        self.summaries, self.plans = [], []
        self.node.create_subscription(MoveSummary, "move_summary", self.summaries.append,
                                      LATCHED_QOS)
        self.node.create_subscription(Plan, "plans", self.plans.append, LATCHED_QOS)
        from sensor_msgs.msg import JointState

        from robust_traj_interfaces.msg import Sway
        self.sway, self.joint_states = [], []
        self.node.create_subscription(Sway, "sway", self.sway.append, STREAM_QOS)
        self.node.create_subscription(JointState, "joint_states", self.joint_states.append,
                                      STREAM_QOS)
        if not self.client.wait_for_service(timeout_sec=20):
            raise RuntimeError("planner_node's service did not appear:\n"
                               + self.planner.output())

    def reset_plant(self):
        """The plant at rest at its initial position, nothing queued: each move test
        starts from the same state whatever ran before."""
        from std_srvs.srv import Trigger

        from ros_support import call
        if not hasattr(self, "_reset"):
            self._reset = self.node.create_client(Trigger, "reset")
            assert self._reset.wait_for_service(timeout_sec=20)
        res = call(self.node, self._reset, Trigger.Request(), timeout=30)
        assert res.success, res.message

    def request(self, **fields):
        from ros_support import plan_request
        return plan_request(**fields)

    def close(self):
        import rclpy
        self.node.destroy_node()
        rclpy.shutdown()
        codes = {"planner": self.planner.stop(), "plant": self.plant.stop()}
        return codes


@pytest.fixture(scope="session")
def ros_system(tmp_path_factory):
    system = RosSystem(tmp_path_factory.mktemp("ros"))
    yield system
    codes = system.close()
    assert codes == {"planner": 0, "plant": 0}, (
        f"nodes did not shut down cleanly: {codes}\n{system.planner.output()}\n"
        f"{system.plant.output()}")
