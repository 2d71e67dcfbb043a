"""rotochute demo's choice of simulated world (the flight itself runs in `make demo`)."""

from __future__ import annotations

import argparse

import pytest

from rotochute_sim.cli import demo
from rotochute_sim.errors import UserError
from rotochute_sim.nodes.sim_node import configure_parser as sim_node_options
from rotochute_sim.worlds.mismatch import MismatchWorld


@pytest.mark.parametrize("world", ["mismatch", "second_build"])
def test_demo_flies_any_shipped_world_with_the_hidden_effect(world):
    args = demo.vehicle_args(world, "climb_inflow:k=0.15")
    assert args == ["--world", f"{world}:climb_inflow:k=0.15"]
    p = argparse.ArgumentParser()
    sim_node_options(p)
    parsed = p.parse_args(args)  # what sim-node will be given, and the world it builds
    w = MismatchWorld.from_spec(parsed.world)
    assert w.name == world and w.effects == {"climb_inflow": {"k": 0.15}}


def test_demo_flies_the_model_with_the_effect_or_refuses_an_unknown_world(tmp_path):
    assert demo.vehicle_args("model", "yaw_torque") == ["--effect", "yaw_torque"]
    p = argparse.ArgumentParser()
    demo.configure_parser(p)
    args = p.parse_args(["--world", "earth", "--out", str(tmp_path / "out")])
    with pytest.raises(UserError, match="'earth': not a world .*mismatch, second_build, or model"):
        demo.run(args)
    assert not (tmp_path / "out").exists()  # refused before anything was flown or written
