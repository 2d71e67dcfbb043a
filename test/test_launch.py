"""launch/rotochute.launch.py: it parses, builds its description, and names executables and parameters that exist.

`launch` and `launch_ros` are not installed here, so the file is run against small
stand-ins that record what it asks for; what it names is checked against setup.py's
console scripts and the parameters the nodes declare.
"""

import ast
import importlib.util
import re
import sys
import types
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
LAUNCH = REPO / "launch" / "rotochute.launch.py"


class _Recorded:
    """Stand-in for a launch class: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _stub_modules() -> dict[str, types.ModuleType]:
    names = {
        "launch": ["LaunchDescription"],
        "launch.actions": ["DeclareLaunchArgument"],
        "launch.conditions": ["IfCondition"],
        "launch.substitutions": ["LaunchConfiguration"],
        "launch_ros": [],
        "launch_ros.actions": ["Node"],
        "launch_ros.parameter_descriptions": ["ParameterValue"],
    }
    mods = {}
    for mod, classes in names.items():
        m = types.ModuleType(mod)
        for c in classes:
            setattr(m, c, type(c, (_Recorded,), {}))
        mods[mod] = m
    return mods


def _console_scripts() -> set[str]:
    text = (REPO / "setup.py").read_text()
    return set(re.findall(r'"(\w+) = [\w.]+:main"', text))


def _declared_parameters(executable: str) -> set[str]:
    from msg_bridges.teleop_bridge import ROS_PARAMS
    from rotochute_sim.nodes.sim_node import PARAMETERS

    common = {"use_sim_time"}
    return common | {
        "sim_node": set(PARAMETERS),
        "teleop_bridge": set(ROS_PARAMS) | {"cmd_vel_type"},
    }.get(executable, set())


def test_launch_file_parses_and_is_shipped():
    ast.parse(LAUNCH.read_text())  # a syntax error fails here
    setup = (REPO / "setup.py").read_text()
    assert 'glob("*.launch.py")' in setup and "share/{PACKAGE}/launch" in setup
    cfg = (REPO / "setup.cfg").read_text()
    assert "script_dir=$base/lib/rotochute_sim" in cfg and "install_scripts=$base/lib/rotochute_sim" in cfg


def test_launch_description_names_existing_executables_and_parameters(monkeypatch):
    try:  # (the repository's launch/ folder imports as an empty namespace package: not the real one)
        import launch

        real = hasattr(launch, "LaunchDescription")
    except ImportError:
        real = False
    if not real:
        for name, mod in _stub_modules().items():
            monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location("rotochute_launch", LAUNCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    desc = mod.generate_launch_description()
    if real:
        pytest.skip("launch installed: the description was built by the real launch")
    entities = desc.args[0]
    nodes = [e for e in entities if type(e).__name__ == "Node"]
    declared = {e.args[0] for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    scripts = _console_scripts()
    assert {n.kwargs["executable"] for n in nodes} == {"sim_node", "estimator_node", "teleop_bridge", "recorder"}
    for n in nodes:
        assert n.kwargs["package"] == "rotochute_sim"
        assert n.kwargs["executable"] in scripts, n.kwargs["executable"]
        assert n.kwargs["namespace"].args == ("namespace",)  # every node in the vehicle's namespace
        for params in n.kwargs.get("parameters", []):
            unknown = set(params) - _declared_parameters(n.kwargs["executable"])
            assert not unknown, f"{n.kwargs['executable']}: unknown parameters {unknown}"
        for v in [*[x for p in n.kwargs.get("parameters", []) for x in p.values()], *n.kwargs.get("arguments", [])]:
            inner = v.args[0] if type(v).__name__ == "ParameterValue" else v
            if type(inner).__name__ == "LaunchConfiguration":
                assert inner.args[0] in declared, inner.args[0]
    rec = next(n for n in nodes if n.kwargs["executable"] == "recorder")
    assert type(rec.kwargs["condition"]).__name__ == "IfCondition"  # optional
    assert rec.kwargs["condition"].args[0].args == ("record",)


def test_console_scripts_accept_ros_args():
    """Every script the launch file starts parses its own options out of what launch appends."""
    from rotochute_sim.nodes.ros_env import split_ros_args

    own, ros = split_ros_args(["-o", "bag", "--ros-args", "-r", "__ns:=/r1", "-p", "use_sim_time:=true"], "recorder")
    assert own == ["-o", "bag"]
    assert ros == ["recorder", "-o", "bag", "--ros-args", "-r", "__ns:=/r1", "-p", "use_sim_time:=true"]
    assert split_ros_args(["--attitude", "paper"]) == (["--attitude", "paper"], None)
