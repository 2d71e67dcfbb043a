"""ament_python / pip package for the hopping rotochute simulator."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "rotochute_sim"
params = sorted(str(p) for p in Path("params").glob("*.yaml"))
world_params = sorted(str(p) for p in Path("params/worlds").glob("*.yaml"))
launch = sorted(str(p) for p in Path("launch").glob("*.launch.py"))

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*", "msg_bridges"]),
    package_data={PACKAGE: ["py.typed"]},  # PEP 561: the package's type hints are for users' type checkers
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/params", params),
        (f"share/{PACKAGE}/params/worlds", world_params),
        (f"share/{PACKAGE}/launch", launch),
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
        "threadpoolctl",  # one BLAS thread in parallel_map's workers (analysis/parallel.py)
    ],
    extras_require={
        "ros": [
            "ros-jazzy-rclpy",
            "ros-jazzy-common-interfaces",
            "ros-jazzy-rmw-fastrtps-cpp",
            "ros-jazzy-nav-msgs",
            "ros-jazzy-visualization-msgs",
            "ros-jazzy-std-srvs",
            "ros-jazzy-diagnostic-msgs",
            "ros-jazzy-ament-index-python",
            "mcap",  # rotochute record --recover reads a killed recorder's mcap up to its damaged end
        ],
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
            "pillow",  # the browser tests read their screenshots
        ],
    },
    zip_safe=False,  # PEP 561: type checkers read py.typed from a directory, not a zip
    maintainer="rotochute_sim developers",
    description="Hopping rotochute simulator (ROS 2 Jazzy) and model-vs-measurement tools",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "rotochute = rotochute_sim.cli.main:main",
            "sim_node = rotochute_sim.nodes.sim_node:main",
            "estimator_node = rotochute_sim.nodes.estimator_node:main",
            "teleop_bridge = msg_bridges.teleop_bridge:main",
            "hop_sequence = rotochute_sim.nodes.hop_sequence:main",
            "recorder = rotochute_sim.nodes.recorder:main",
        ],
    },
)
