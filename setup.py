"""ament_python package robust_traj; also installable with pip."""
import re
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "robust_traj"
# the version lives in package.xml only (robust_traj.__version__ reads it back)
VERSION = re.search(r"<version>\s*([^<\s]+)\s*</version>",
                    (Path(__file__).resolve().parent / "package.xml").read_text()).group(1)

setup(
    name=PACKAGE,
    version=VERSION,
    packages=find_packages(exclude=["test", "test.*", "bench", "bench.*",
                                    "robust_traj_interfaces*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools", "numpy", "scipy", "casadi", "PyYAML"],
    # optional features (without them the command says which extra it needs, exit 2);
    # package.xml declares the same as rosdep keys
    extras_require={
        "bags": ["rosbags"],            # analyze-bag (and bag_recorder on the PyPI ROS)
        "plot": ["matplotlib"],         # analyze-bag --plot, compare/sweep --out, the demo
        "blas": ["threadpoolctl"],      # BLAS held to one thread during a solve
        "all": ["rosbags", "matplotlib", "threadpoolctl"],
    },
    zip_safe=True,
    maintainer="robust_traj developers",
    maintainer_email="robust-traj@example.invalid",
    description="Robust rest-to-rest trajectory planning for underactuated machines",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={"console_scripts": [
        "robust-traj = robust_traj.apps.cli:main",
        "planner_node = robust_traj.ros.entry:planner_node",
        "plant_node = robust_traj.ros.entry:plant_node",
        "execute_plan = robust_traj.ros.entry:execute_plan",
        "bag_recorder = robust_traj.ros.entry:bag_recorder",
    ]},
)
