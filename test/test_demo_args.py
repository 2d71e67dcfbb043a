"""rotochute demo's choice of simulated world (the flight itself runs in `make demo`)."""

from __future__ import annotations

import argparse

import pytest

from rotochute_sim.cli import demo
from rotochute_sim.errors import UserError
from rotochute_sim.nodes.sim_node import configure_parser as sim_node_options
from rotochute_sim.worlds.mismatch import MismatchWorld


@pytest.mark.parametrize("world", ["mismatch", "second_build", "third_build"])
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
    with pytest.raises(UserError, match="'earth': not a world .*mismatch, second_build, third_build, or model"):
        demo.run(args)
    assert not (tmp_path / "out").exists()  # refused before anything was flown or written


def test_the_demo_says_what_it_could_not_tell_apart_and_how_to_plan_the_flight_that_would(tmp_path):
    """The summary names each confounded pair of the diagnosis (the hidden effect may be one of them) and the plan
    command for the first pair, which rotochute plan accepts as printed."""
    from rotochute_sim.cli import plan

    bag = tmp_path / "demo.mcap"
    diag = {"confounded": [["rotor.thrust_lin+rotor.thrust_quad", "climb_inflow"], ["battery_sag", "climb_inflow"]]}
    lines = demo.confounded_lines(diag, [bag])
    assert len(lines) == 3
    assert lines[0].endswith("rotor.thrust_lin+rotor.thrust_quad or climb_inflow")
    assert lines[1].endswith("battery_sag or climb_inflow")
    command = lines[2].split("rotochute plan ", 1)[1].split()
    p = argparse.ArgumentParser()
    plan.configure_parser(p)
    args = p.parse_args(command)
    assert args.between == ["rotor.thrust_lin+rotor.thrust_quad", "climb_inflow"]
    assert demo.confounded_lines({"confounded": []}, [bag]) == [] == demo.confounded_lines({}, [bag])


def test_fit_starts_from_the_explanations_constants_in_their_files_units(tmp_path):
    """diagnose reports its constants in SI; the overlay the demo hands fit loads back to the same SI values; the
    explanation's effects go to fit as --effect arguments from their values."""
    from rotochute_sim.model.params import load_params

    terms = [
        {"name": "climb_inflow", "kind": "effect", "params": {"k": 0.13}},
        {"name": "vehicle.cg_F[1]", "kind": "parameter", "params": {"vehicle.cg_F[1]": -0.006}},
        {"name": "thrust", "kind": "parameter", "params": {"rotor.thrust_lin": 4e-4, "rotor.thrust_quad": -2e-8}},
    ]
    args = demo.start_overlay(terms, tmp_path / "explained.yaml")
    assert args == ["--params", str(tmp_path / "explained.yaml")]
    P0, P = load_params(), load_params([args[1]])
    assert P.get("vehicle.cg_F")[1] == pytest.approx(-0.006)
    assert P.get("vehicle.cg_F")[[0, 2]] == pytest.approx(P0.get("vehicle.cg_F")[[0, 2]])
    assert P.get("rotor.thrust_lin") == pytest.approx(4e-4) and P.get("rotor.thrust_quad") == pytest.approx(-2e-8)
    assert P.effects == {}  # the effects are fitted through --effect, not the overlay
    assert demo.start_overlay(terms[:1], tmp_path / "none.yaml") == [] and not (tmp_path / "none.yaml").exists()
    # every library effect of the explanation goes to fit, from its values, in the explanation's order
    both = [terms[0], {"name": "mine.py:Drift", "kind": "effect", "params": {}}, *terms[1:]]
    both.append({"name": "yaw_torque", "kind": "effect", "params": {"c_q": 2e-9}})
    assert demo.effect_arguments(both) == ["--effect", "climb_inflow:k=0.13", "--effect", "yaw_torque:c_q=2e-09"]


def test_the_summary_shows_fitted_constants_in_their_files_units():
    from rotochute_sim.model.params import RPM, load_params

    P = load_params()
    assert demo.shown("rotor.thrust_lin", 1.8e-4 / RPM, P) == "rotor.thrust_lin = 0.00018 N/rpm"
    assert demo.shown("vehicle.cg_F[1]", 6.8e-4, P) == "vehicle.cg_F[1] = 0.068 cm"
    assert demo.shown("k", 0.0914, P) == "k = 0.0914"


def test_the_planned_flight_is_flown_as_the_plan_wrote_it_and_held_to_its_length(tmp_path):
    """The plan's best flight (its JSON, as rotochute plan prints it) becomes the pilot's commands: the plan's rows,
    then its last command held to the flight's length (the recording lasts the flight); a flight that does not
    start at rest (a drop) or no flight at all is not flown; the summary names the flight by its settings."""
    plan = {
        "trials": [
            {
                "kind": "hop",
                "settings": {"rpm": 3600.0, "pulse_s": 1.1, "psi_im_deg": -180.0},
                "commands": [
                    {"time_s": 0.0, "rotor_speed_cmd_rpm": 0.0, "servo_cmd_deg": 180.0},
                    {"time_s": 0.5, "rotor_speed_cmd_rpm": 3600.0, "servo_cmd_deg": 180.0},
                    {"time_s": 1.6, "rotor_speed_cmd_rpm": 0.0, "servo_cmd_deg": 180.0},
                ],
                "init": None,
                "duration_s": 3.1,
            }
        ]
    }
    rows = demo.planned_commands(plan)
    assert rows == ((0.0, 0.0, 180.0), (0.5, 3600.0, 180.0), (1.6, 0.0, 180.0), (3.1, 0.0, 180.0))
    assert demo.flight_text(plan) == "a hop (3600 rpm, 1.1 s pulse, mass at -180 deg)"
    drop = {"trials": [dict(plan["trials"][0], kind="drop", init={"altitude": 1.2})]}
    assert demo.planned_commands(drop) is None and demo.planned_commands({"trials": []}) is None
    # the rows as the pilot reads them: hop-sequence's profile
    from rotochute_sim.trials.profiles import profile_commands

    path = tmp_path / "planned.csv"
    path.write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n" + "".join(f"{t},{r},{s}\n" for t, r, s in rows))
    t, rotor, _ = profile_commands(path)
    assert list(t) == [0.0, 0.5, 1.6, 3.1] and rotor[1] > 0 and rotor[-1] == 0.0


def test_after_the_planned_flight_the_summary_names_what_both_could_not_tell_apart_and_the_next_plan(tmp_path):
    """After the planned flight the pairs both recordings leave are named, with the plan command over both bags
    that proposes the next flight (the demo plans once: said, not flown), which rotochute plan accepts as printed."""
    from rotochute_sim.cli import plan

    diag = {"confounded": [["climb_inflow", "battery_sag"]]}
    assert demo.confounded_lines(diag, None) == ["could not tell apart:          climb_inflow or battery_sag"]
    bags = [tmp_path / "flight_bag", tmp_path / "planned_bag"]
    lines = demo.confounded_lines(diag, bags, label="the next flight")
    assert lines[0] == "could not tell apart:          climb_inflow or battery_sag"
    assert lines[1].startswith("the next flight that would:    rotochute plan ")
    p = argparse.ArgumentParser()
    plan.configure_parser(p)
    args = p.parse_args(lines[1].split("rotochute plan ", 1)[1].split())
    assert args.between == ["climb_inflow", "battery_sag"] and args.trials == [str(b) for b in bags]
    terms = [
        {"name": "climb_inflow", "kind": "effect", "params": {"k": 0.11}},
        {
            "name": "rotor.thrust_lin+rotor.thrust_quad",
            "kind": "parameter",
            "params": {"rotor.thrust_lin": 1e-4, "rotor.thrust_quad": 1e-7},
        },
    ]
    assert demo.named_text(terms) == "climb_inflow, rotor.thrust_lin, rotor.thrust_quad"
    assert demo.free_parameters(terms) == ["rotor.thrust_lin", "rotor.thrust_quad"]


def test_the_demo_plans_for_a_confounded_pair_first_else_for_its_most_correlated_constants():
    """What the demo flies next: the first confounded pair (--between), else the explanation's most correlated
    constants (--identify: only their combination is identified), else nothing; rotochute plan accepts either."""
    from rotochute_sim.cli import plan

    corr = [
        {"a": "vehicle.mass", "b": "rotor.thrust_lin", "correlation": 0.91},
        {"a": "rotor.thrust_lin", "b": "rotor.thrust_quad", "correlation": -0.95},
    ]
    assert demo.plan_question({"confounded": [["climb_inflow", "battery_sag"]], "correlations": corr}) == (
        "between",
        ["climb_inflow", "battery_sag"],
    )
    mode, pair = demo.plan_question({"confounded": [], "correlations": corr})
    assert (mode, pair) == ("identify", ["rotor.thrust_lin", "rotor.thrust_quad"])
    assert demo.plan_question({"confounded": [], "correlations": []}) is None and demo.plan_question({}) is None
    p = argparse.ArgumentParser()
    plan.configure_parser(p)
    assert p.parse_args(["bag", f"--{mode}", *pair]).identify == pair
