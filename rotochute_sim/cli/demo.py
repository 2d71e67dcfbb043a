"""`rotochute demo`: the main job, told end to end.

A flight in the simulated world through the ROS 2 nodes, where the world has a
physical effect the model lacks; recorded to a bag; then the model is held against
that recording: compare, diagnose (the explanation: which constants are off, which physics
is missing; each hop held out in turn, --folds hops); where it cannot tell two candidates
apart, `plan` proposes the flight that would, the pilot flies it in the same world and both
recordings are diagnosed; fit the explanation jointly (the effect and the constants it names,
from its values, on every recording), compare the first recording again.
The world is the mismatch world (rotochute_sim.worlds): an independent build of the
vehicle, different from the model in form as a real one is, with the hidden effect on
top (``--world second_build`` or ``third_build`` flies another build of params/worlds, ``--world model`` the model
itself plus the effect, as before).

    sim-node --world mismatch:climb_inflow:k=0.15 (the "real" vehicle) ─┐
    hop-sequence --profile demo_commands.csv (the pilot)          ├─ DDS on localhost
    record -o demo_out/flight.bag (the Vicon PC)                 ─┘
    compare / diagnose [/ plan --between A B, fly it, diagnose both] / fit --effect ... --free ...
    / compare --params fitted.yaml (the engineer)

Each step is the same `rotochute` command a user would type; the demo prints them.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from rotochute_sim.effects import library_effects
from rotochute_sim.errors import UserError
from rotochute_sim.model.params import Params, in_file_unit, load_params, write_overlay

#: the pilot's commands: two hops with the internal mass in two directions (time s, rpm, deg); the second
#: hop waits until the vehicle has stopped rocking from the first landing (~3 s), so each hop starts at rest
DEMO_COMMANDS = ((0.0, 0, 180), (0.5, 3000, 180), (1.6, 0, 180), (5.0, 0, 0), (6.5, 3200, 0), (7.6, 0, 0), (10.0, 0, 0))


def start_overlay(terms: list[dict], path: Path, P: Params | None = None) -> list[str]:
    """The explanation's constants (SI, as diagnose reports them) as an overlay fit starts from: its arguments
    (``P``: the shipped parameters, the files' units; read if not given)."""
    values = {k: v for t in terms if t.get("kind") == "parameter" for k, v in (t.get("params") or {}).items()}
    if not values:
        return []
    P = P if P is not None else load_params()
    write_overlay(path, values, P=P, comment="the explanation's constants, as diagnose left them")
    return ["--params", str(path)]


def library_terms(terms: list[dict]) -> list[dict]:
    """The explanation's effects that are library effects (what fit --effect and an overlay can name), in its order."""
    library = library_effects()
    return [t for t in terms if t.get("kind") == "effect" and t["name"] in library]


def effect_arguments(terms: list[dict]) -> list[str]:
    """The explanation's library effects as fit's --effect NAME:k=v arguments (from their values), in its order."""
    out = []
    for t in library_terms(terms):
        start = ",".join(f"{k}={v:.6g}" for k, v in (t.get("params") or {}).items())
        out += ["--effect", f"{t['name']}:{start}" if start else t["name"]]
    return out


def free_parameters(terms: list[dict]) -> list[str]:
    """The explanation's constants (section.key), in its order: what fit frees."""
    return [k for t in terms if t.get("kind") == "parameter" for k in (t.get("params") or {t["name"]: 0})]


def named_text(terms: list[dict]) -> str:
    """What an explanation names, for the summary: its library effects, then its constants."""
    return ", ".join([t["name"] for t in library_terms(terms)] + free_parameters(terms))


def shown(key: str, si: float, P: Params) -> str:
    """``key = value unit`` of a fitted value in its file's unit, as diagnose prints it (an effect's parameter in SI)."""
    return f"{key} = {in_file_unit(P, key, si)}"


def confounded_pairs(diag: dict) -> list[list[str]]:
    """The pairs of candidates the diagnosis could not tell apart."""
    return [list(p) for p in diag.get("confounded") or [] if len(p) == 2]


def plan_question(diag: dict) -> tuple[str, list[str]] | None:
    """What the demo plans a flight for: ('between', pair) for the first pair the diagnosis could not tell apart,
    else ('identify', pair) for the most correlated constants of its explanation (only their combination is
    identified: a flight that moves them apart pins each), else None."""
    pairs = confounded_pairs(diag)
    if pairs:
        return "between", pairs[0]
    corr = [c for c in diag.get("correlations") or [] if c.get("a") and c.get("b")]
    if corr:
        worst = max(corr, key=lambda c: abs(float(c.get("correlation", 0.0))))
        return "identify", [worst["a"], worst["b"]]
    return None


def confounded_lines(diag: dict, bags: Sequence[Path | str] | None, label: str = "the flight") -> list[str]:
    """The pairs the diagnosis could not tell apart in these flights, as the demo's summary prints them, and (with the
    ``bags`` it diagnosed) the `rotochute plan` command that proposes the flight that would tell the first pair apart."""
    pairs = confounded_pairs(diag)
    if not pairs:
        return []
    lines = [f"could not tell apart:          {a} or {b}" for a, b in pairs]
    if bags is not None:
        a, b = pairs[0]
        lines.append(f"{label + ' that would:':<31}rotochute plan {' '.join(map(str, bags))} --between {a} {b}")
    return lines


def planned_commands(plan: dict) -> tuple[tuple[float, float, float], ...] | None:
    """The plan's best flight as the pilot's commands (time s, rpm, deg), held to the flight's length so the recording
    lasts it; None if the plan proposes none the pilot can fly from rest."""
    trials = plan.get("trials") or []
    if not trials or trials[0].get("init") is not None or not trials[0].get("commands"):
        return None
    best = trials[0]
    rows = [(float(c["time_s"]), float(c["rotor_speed_cmd_rpm"]), float(c["servo_cmd_deg"])) for c in best["commands"]]
    end = float(best.get("duration_s", rows[-1][0]))
    if end > rows[-1][0]:
        rows.append((end, rows[-1][1], rows[-1][2]))
    return tuple(rows)


def flight_text(plan: dict) -> str:
    """The plan's best flight in a few words (its settings), for the demo's lines."""
    best = (plan.get("trials") or [{}])[0]
    st = best.get("settings") or {}
    words = {"rpm": "{:.0f} rpm", "pulse_s": "{:g} s pulse", "psi_im_deg": "mass at {:+.0f} deg"}
    text = ", ".join(words[k].format(v) for k, v in st.items() if k in words and isinstance(v, (int, float)))
    return f"a {best.get('kind', 'flight')}" + (f" ({text})" if text else "")


def configure_parser(p: argparse.ArgumentParser) -> None:
    """Options of `rotochute demo`."""
    p.add_argument(
        "--out", default="demo_out", help="folder for everything the demo writes (default demo_out; replaced)"
    )
    p.add_argument(
        "--hidden-effect",
        default="climb_inflow:k=0.15",
        metavar="E",
        help="the effect the simulated world has and the model lacks (default climb_inflow:k=0.15)",
    )
    p.add_argument(
        "--world",
        default="mismatch",
        metavar="WORLD",
        help="the simulated world: an independent build of the vehicle (params/worlds: mismatch, the default, or "
        "second_build, third_build) or the model itself",
    )
    p.add_argument(
        "--real-time-factor",
        type=float,
        default=1.0,
        help="pace of the simulated flight (default 1 = real time; 0 = as fast as possible)",
    )


def _num(v: object) -> str:
    """A number (or a list of them) to 4 significant digits, for the summary."""
    if isinstance(v, (int, float)):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_num(x) for x in v) + "]"
    return str(v)


def _world_text(world: str) -> str:
    return f"the {world} world, an independent build of the vehicle" if world != "model" else "the model itself"


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "rotochute_sim.cli.main", *args]


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _show(cmd: list[str]) -> None:
    _say("  $ rotochute " + " ".join(cmd[3:]))


def _run_json(cmd: list[str], env: dict[str, str], what: str) -> dict:
    _show(cmd)
    t0 = time.monotonic()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise UserError(f"demo: {what} failed (exit {r.returncode}): {r.stderr.strip().splitlines()[-1:] or ''}")
    _say(f"    ({time.monotonic() - t0:.0f} s)")
    return json.loads(r.stdout)


def _try_json(cmd: list[str], env: dict[str, str], what: str) -> dict:
    """_run_json of a step the story can go on without: its failure said, {} returned."""
    try:
        return _run_json(cmd, env, what)
    except UserError as e:
        _say(f"    {e}: the story goes on without it")
        return {}


def vehicle_args(world: str, hidden: str) -> list[str]:
    """sim-node's arguments for the simulated vehicle: a world of params/worlds with the hidden effect, or the model
    with it as an effect (``world`` "model")."""
    return ["--world", f"{world}:{hidden}"] if world != "model" else ["--effect", hidden]


def fly_and_record(
    out: Path,
    hidden: str,
    rtf: float,
    env: dict[str, str],
    world: str = "mismatch",
    commands: tuple[tuple[float, float, float], ...] = DEMO_COMMANDS,
    name: str = "flight",
) -> Path:
    """Run sim-node (the world with the hidden effect), the pilot's hop-sequence of ``commands`` (time s, rpm, deg)
    and the recorder; return the bag (``out``/NAME_bag)."""
    cmds = out / ("demo_commands.csv" if name == "flight" else f"{name}_commands.csv")
    cmds.write_text("time_s,rotor_speed_cmd_rpm,servo_cmd_deg\n" + "".join(f"{t},{r},{s}\n" for t, r, s in commands))
    bag = out / f"{name}_bag"
    rec_cmd = _cli("record", "-o", str(bag), "--storage", "mcap")
    vehicle = vehicle_args(world, hidden)
    sim_cmd = _cli("sim-node", *vehicle, "--name", f"demo-{name}", "--real-time-factor", str(rtf))
    seq_cmd = _cli("hop-sequence", "--profile", str(cmds), "--clock", "sim", "--wait-subscribers", "2")
    procs: list[subprocess.Popen] = []
    try:
        _show(rec_cmd)
        rec = subprocess.Popen(rec_cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        procs.append(rec)
        lines: list[str] = []
        reader = threading.Thread(target=lambda: lines.extend(iter(rec.stderr.readline, "")), daemon=True)
        reader.start()
        _show(sim_cmd)
        sim = subprocess.Popen(sim_cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        procs.append(sim)
        deadline = time.monotonic() + 60
        while not any("first message on /clock" in ln for ln in lines):
            if time.monotonic() > deadline or sim.poll() is not None or rec.poll() is not None:
                err = sim.stderr.read() if sim.poll() is not None else ""
                raise UserError(f"demo: the simulator or recorder did not start ({err.strip()[-300:]})")
            time.sleep(0.05)
        _show(seq_cmd)
        seq = subprocess.run(seq_cmd, env=env, capture_output=True, text=True, timeout=300)
        if seq.returncode != 0:
            raise UserError(f"demo: hop-sequence failed: {seq.stderr.strip()[-300:]}")
        for p in (sim, rec):
            p.send_signal(signal.SIGINT)
        sim.wait(timeout=30)
        rec.wait(timeout=30)
        reader.join(timeout=5)
        if rec.returncode != 0:
            raise UserError(f"demo: the recorder failed: {''.join(lines)[-300:]}")
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    return bag


def run(args: argparse.Namespace) -> int:
    """Fly, record, compare, diagnose, fit the explanation jointly, compare again; print the errors."""
    from rotochute_sim.analysis.replay import less_text
    from rotochute_sim.worlds.build import world_names  # here, not in the parser: the worlds load numba

    if args.world not in (*world_names(), "model"):
        raise UserError(f"demo --world '{args.world}': not a world (have: {', '.join(world_names())}, or model)")
    out = Path(args.out).resolve()
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    t_start = time.monotonic()

    step = iter(range(1, 100))
    _say(
        f"{next(step)}. flying two hops in the simulated world ({_world_text(args.world)}), which has an effect the"
        f" model lacks ({args.hidden_effect}), through the ROS 2 nodes, recorded to a bag:"
    )
    bag = fly_and_record(out, args.hidden_effect, args.real_time_factor, env, args.world)

    _say(f"{next(step)}. comparing the model (no effect) with the recording:")
    before = _run_json(_cli("compare", str(bag), "--json", "--report", str(out / "compare_before")), env, "compare")

    # one recording of two hops: each hop held out in turn checks every term against over-fitting (--folds hops)
    _say(f"{next(step)}. diagnosing what the model as shipped gets wrong (constants off, physics missing):")
    diag = _run_json(
        _cli("diagnose", str(bag), "--folds", "hops", "--json", "--report", str(out / "diagnose")), env, "diagnose"
    )
    _say(f"    verdict: {diag.get('verdict', '')}")
    first = diag
    bags = [bag]
    plan: dict = {}
    question = plan_question(diag)
    if question:  # what to fly next: the flight that settles it, flown and diagnosed with the first
        mode, (a, b) = question
        _say(
            f"{next(step)}. planning the flight that "
            + (
                f"tells {a} and {b} apart"
                if mode == "between"
                else f"pins {a} and {b} down (only their combination is identified)"
            )
            + " (what the pilot can fly from rest):"
        )
        plan = _try_json(
            _cli(
                "plan",
                str(bag),
                f"--{mode}",
                a,
                b,
                "--kinds",
                "hop,two_step",
                "--budget",
                "1",
                "--out",
                str(out / "plan"),
                "--report",
                str(out / "plan"),
                "--json",
            ),
            env,
            "plan",
        )
        planned = planned_commands(plan) if plan else None
        if planned is None:
            _say("    no flight from rest to fly: the explanation stays as it is")
        else:
            _say(f"    {flight_text(plan)}: {(plan['trials'][0].get('why') or '').strip()}")
            _say(f"{next(step)}. flying it in the same world, recorded to a second bag:")
            bags.append(
                fly_and_record(out, args.hidden_effect, args.real_time_factor, env, args.world, planned, name="planned")
            )
            _say(f"{next(step)}. diagnosing both recordings:")
            diag = _run_json(
                _cli("diagnose", *map(str, bags), "--folds", "hops", "--json", "--report", str(out / "diagnose_both")),
                env,
                "diagnose",
            )
            _say(f"    verdict: {diag.get('verdict', '')}")
    terms = diag.get("explanation") or []
    shipped = load_params()  # the files' units the constants are written and shown in
    free = free_parameters(terms)
    effects = effect_arguments(terms)
    named = named_text(terms)

    fitted = out / "fitted.yaml"
    fit: dict = {}
    if effects or free:
        sets = start_overlay(terms, out / "explained.yaml", shipped)
        _say(
            f"{next(step)}. fitting the explanation jointly ({named}), from its values, to the "
            f"recording{'s' if len(bags) > 1 else ''} (the constants within their ranges in params/):"
        )
        fit = _run_json(
            _cli(
                "fit",
                *map(str, bags),
                *effects,
                *(["--free", *free] if free else []),
                *sets,
                "--json",
                "--out",
                str(fitted),
                "--report",
                str(out / "fit"),
            ),
            env,
            "fit",
        )
    else:
        _say(f"{next(step)}. the explanation names nothing: no fit")

    _say(f"{next(step)}. comparing the first recording again" + (" with the fitted explanation:" if fit else ":"))
    overlays = ["--params", str(fitted)] if fit else []
    after = _run_json(
        _cli("compare", str(bag), *overlays, "--json", "--report", str(out / "compare_after")), env, "compare"
    )

    b, a = before["overall"], after["overall"]
    drop = 1.0 - a["rms_position_mm"] / b["rms_position_mm"] if b["rms_position_mm"] > 0 else 0.0
    params = ", ".join(shown(k, v, shipped) for k, v in (fit.get("params") or {}).items())
    print(f"hidden in the simulated world: {args.hidden_effect} ({_world_text(args.world)})")
    if plan:
        print(
            f"diagnose named:                {named_text(first.get('explanation') or []) or 'nothing'} (the first recording)"
        )
        for line in confounded_lines(first, [bag]):
            print(line)
        if question and question[0] == "identify":
            print(f"only a combination identified: {' and '.join(question[1])}")
        if len(bags) > 1:
            print(f"flown next (plan):             {flight_text(plan)}")
            print(f"diagnose of both named:        {named or 'nothing'}")
            for line in confounded_lines(diag, bags, label="the next flight"):  # one plan per demo: said, not flown
                print(line)
    else:
        print(f"diagnose named:                {named or 'nothing'}")
        for line in confounded_lines(diag, [bag]):
            print(line)
    print(f"fit found:                     {params or '-'}")
    for w in fit.get("warnings") or []:
        print(f"  fit warned: {w}")
    print(
        "output errors (model vs the recording; 'restart' = how the model is run through it: hops = a new run "
        "before each hop, landings = also one before each landing):"
    )
    print(
        f"  compare:  position {b['rms_position_mm']:8.1f} mm RMS before -> {a['rms_position_mm']:6.1f} mm after "
        f"({less_text(drop)}), attitude {b['rms_attitude_deg']:6.2f} -> {a['rms_attitude_deg']:6.2f} deg "
        f"(restart: {b.get('restart')})"
    )
    db, fb, fa = diag.get("before", {}), fit.get("before", {}), fit.get("after", {})
    if db.get("rms_position_mm") is not None:
        print(
            f"  diagnose: position {db['rms_position_mm']:8.1f} mm RMS before, attitude {db['rms_attitude_deg']:6.2f} deg "
            f"(restart: {db.get('restart')})"
        )
    if fb.get("rms_position_mm") is not None and fa.get("rms_position_mm") is not None:
        print(
            f"  fit:      position {fb['rms_position_mm']:8.1f} mm RMS before -> {fa['rms_position_mm']:6.1f} mm after, "
            f"attitude {fb['rms_attitude_deg']:6.2f} -> {fa['rms_attitude_deg']:6.2f} deg (restart: {fb.get('restart')})"
        )
    for ph in ("powered_flight", "unpowered_flight", "contact"):
        pb, pa = before["phases"].get(ph, {}), after["phases"].get(ph, {})
        if pb.get("rms_position_mm") is not None and pa.get("rms_position_mm") is not None:
            print(
                f"  {ph.replace('_', ' '):<17} {pb['rms_position_mm']:8.1f} mm, {pb['rms_attitude_deg']:6.2f} deg -> "
                f"{pa['rms_position_mm']:6.1f} mm, {pa['rms_attitude_deg']:6.2f} deg (compare, restart: {b.get('restart')})"
            )
    from rotochute_sim.reports import write_story

    story = write_story(
        out,
        compare_before=out / "compare_before",
        compare_after=out / "compare_after",
        diagnose=out / ("diagnose_both" if len(bags) > 1 else "diagnose"),
        fit=out / "fit" if fit else None,
        plan=out / "plan" if plan else None,
        intro=f"A flight in the simulated world, which has an effect the model lacks ({args.hidden_effect}), "
        "recorded to a bag through the ROS 2 nodes; the model as given, diagnosed"
        + (
            "; the flight that tells apart what it could not, planned, flown and diagnosed with the first"
            if plan
            else ""
        )
        + "; fitted and compared again.",
    )
    print(f"reports: {out / 'compare_before' / 'index.html'}")
    print(f"         {out / 'diagnose' / 'index.html'}")
    if plan:
        print(f"         {out / 'plan' / 'index.html'}")
    if len(bags) > 1:
        print(f"         {out / 'diagnose_both' / 'index.html'}")
    if fit:
        print(f"         {out / 'fit' / 'index.html'}")
    print(f"         {out / 'compare_after' / 'index.html'}")
    if fit:
        print(f"overlay: {fitted} (accepted by compare, simulate and sim-node --params)")
    _say(f"demo done in {time.monotonic() - t_start:.0f} s")
    print(f"story (open in a browser): {story}")
    return 0
