"""ament_python / pip package for the hopping rotochute simulator."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "rotochute_sim"
params = sorted(str(p) for p in Path("params").glob("*.yaml"))
world_params = sorted(str(p) for p in Path("params/worlds").glob("*.yaml"))

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*", "msg_bridges"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/params", params),
        (f"share/{PACKAGE}/params/worlds", world_params),
    ],
    python_requires=">=3.10",
    install_requires=[
        "numpy",
        "scipy",
        "numba",
        "pyyaml",
        "matplotlib",
        "rosbags",
        "pandas",
        "plotly",
        "dask",
        "distributed",
        "tqdm",
        "cloudpickle",
    ],
    extras_require={
        "ros": ["ros-jazzy-rclpy", "ros-jazzy-common-interfaces", "ros-jazzy-rmw-fastrtps-cpp"],
        "test": [
            "pytest",
            "pytest-timeout",
            "pytest-xdist",
            "mcap",
            "ruff",
            "nbclient",
            "nbformat",
            "ipykernel",
            "pdoc",
        ],
    },
    zip_safe=True,
    maintainer="rotochute_sim developers",
    description="Hopping rotochute simulator (ROS 2 Jazzy) and model-vs-measurement tools",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "rotochute = rotochute_sim.cli.main:main",
            "sim_node = rotochute_sim.nodes.sim_node:main",
            "estimator_node = rotochute_sim.nodes.estimator_node:main",
            "teleop_bridge = msg_bridges.teleop_bridge:main",
        ],
    },
)
