"""`rotochute reproduce`: the paper's scenarios and the paper-vs-project table of docs/PAPER_TARGETS.md.

Scenarios (initial conditions and command profiles in params/scenarios.yaml):
drop test (D1-D3), flight test (F1-F7), launch angle (H0), hop sequence of Fig. 20
(H1-H8), battery hops and range (B1-B8) and the Fig. 21 trade study (T1).
The runners (``run_drop_test``, ``run_flight_test``, ``run_hop``, ``run_hop_sequence``,
``run_launch_angle``, ``run_trade_study``) return plain dicts in SI units and the
trajectories, so other tools can reuse them.
"""

from __future__ import annotations

import html
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rotochute_sim.errors import UserError
from rotochute_sim.model.frames import tilt as body_tilt
from rotochute_sim.model.params import RPM
from rotochute_sim.model.run import settled_state
from rotochute_sim.model.simulator import Commands, Simulator, Trajectory
from rotochute_sim.model.vehicle import InitialCondition, Model

#: Paper values of docs/PAPER_TARGETS.md: id -> (quantity, unit shown, paper value, which paper value).
#: The paper's simulated value where it gives one, else the measured one (F1).
TARGETS: dict[str, tuple[str, str, float, str]] = {
    "D1": ("drop test: first bounce height (mass center)", "cm", 14.0, "simulated"),
    "D2": ("drop test: peak roll after impact", "deg", 7.5, "simulated"),
    "D3": ("drop test: peak pitch after impact", "deg", 17.0, "simulated"),
    "F1": ("flight test: maximum altitude", "cm", 77.0, "measured"),
    "F2": ("flight test: total range (at touchdown)", "m", 1.57, "simulated"),
    "F3": ("flight test: peak rotor speed", "rpm", 2540.0, "simulated"),
    "F4": ("flight test: maximum thrust", "N", 1.17, "simulated"),
    "F5": ("flight test: maximum power", "W", 22.2, "simulated"),
    "F6": ("flight test: body u at power cut", "m/s", -1.66, "simulated"),
    "F7": ("flight test: body w plateau", "m/s", -0.9, "simulated"),
    "H0": ("launch angle at rest, d_IM = 6 cm", "deg", 1.32, "simulated"),
    "H1": ("hop 1 (2800 rpm): max altitude", "m", 1.07, "simulated"),
    "H2": ("hop 2 (3200 rpm): max altitude", "m", 1.83, "simulated"),
    "H3": ("hop 3 (3600 rpm): max altitude", "m", 2.55, "simulated"),
    "H4": ("hop 4 (4000 rpm): max altitude", "m", 3.11, "simulated"),
    "H5": ("hop 1: horizontal distance (at apex)", "m", 0.82, "simulated"),
    "H6": ("hop 2: horizontal distance (at apex)", "m", 1.00, "simulated"),
    "H7": ("hop 3: horizontal distance (at apex)", "m", 1.20, "simulated"),
    "H8": ("hop 4: horizontal distance (at apex)", "m", 1.31, "simulated"),
    "B1": ("hop 1 profile: hops on 250 mAh", "-", 289.0, "simulated"),
    "B2": ("hop 2 profile: hops on 250 mAh", "-", 245.0, "simulated"),
    "B3": ("hop 3 profile: hops on 250 mAh", "-", 214.0, "simulated"),
    "B4": ("hop 4 profile: hops on 250 mAh", "-", 191.0, "simulated"),
    "B5": ("hop 1 profile: total range", "m", 237.0, "simulated"),
    "B6": ("hop 2 profile: total range", "m", 245.0, "simulated"),
    "B7": ("hop 3 profile: total range", "m", 257.0, "simulated"),
    "B8": ("hop 4 profile: total range", "m", 250.0, "simulated"),
    "T1": ("trade study: max altitude, 4000 rpm, 10 s pulse", "m", 60.0, "simulated"),
}
#: Why a row is outside the band at the shipped calibration (physical cause, what was tried); printed under
#: the table, in the --json row ("note") and in the HTML report for the rows that are out.
#: bench/calibration_notes.md has the detail.
#: why a row is out of band at the shipped calibration (none is now: 28/28; history in
#: bench/calibration_notes.md). A row listed here prints its reason under the table.
REASONS: dict[str, str] = {}
UNEXPECTED = "in band at the shipped calibration (bench/calibration_notes.md): a --set or a changed parameter moved it"
#: factor from SI to the unit shown
SHOW = {"cm": 100.0, "deg": 180.0 / np.pi, "rpm": 1.0 / RPM, "m": 1.0, "N": 1.0, "W": 1.0, "m/s": 1.0, "-": 1.0}
BAND = 0.15  #: the issue's acceptance band on |project/paper - 1|
HOP_GROUPS = {"D": "drop", "F": "flight", "H0": "launch", "H": "hops", "B": "hops", "T": "trade"}


def _log(msg: str, quiet: bool = False) -> None:
    if not quiet:
        print(f"[reproduce] {msg}", file=sys.stderr, flush=True)


def scen(model: Model, key: str) -> Any:
    """A scenario number of params/scenarios.yaml in SI units."""
    return model.params.get(f"scenarios.{key}")


def _first_true(mask: np.ndarray, start: int = 0) -> int:
    idx = np.flatnonzero(mask[start:])
    return int(idx[0]) + start if idx.size else -1


# ---- drop test --------------------------------------------------------------------------------
def run_drop_test(model: Model, record_dt: float = 0.002) -> tuple[dict[str, float], Trajectory]:
    """Drop test, rotor off: first bounce height (m, mass center), peak |roll| and |pitch| after impact (rad)."""
    ic = InitialCondition(
        altitude=scen(model, "drop_altitude"),
        roll=scen(model, "drop_roll"),
        pitch=scen(model, "drop_pitch"),
        p=scen(model, "drop_p"),
        q=scen(model, "drop_q"),
        psi_im=scen(model, "drop_psi_im"),
    )
    sim = Simulator(model, init=ic)
    tr = sim.run(Commands.constant(0.0, ic.psi_im), scen(model, "drop_t_end"), record_dt=record_dt)
    nc = tr.col("n_contact") > 0
    i_hit = _first_true(nc)
    if i_hit < 0:
        raise UserError("drop test: the vehicle never reached the ground (drop_t_end too short?)")
    i_off = _first_true(~nc, i_hit)
    alt = tr.altitude
    if i_off < 0:
        bounce, t_bounce = float("nan"), float("nan")
    else:
        i_next = _first_true(nc, i_off)
        seg = slice(i_off, i_next if i_next > 0 else len(alt))
        k = int(np.argmax(alt[seg])) + i_off
        bounce, t_bounce = float(alt[k]), float(tr.t[k])
    eul = tr.euler[i_hit:]
    rest = model.resting_altitude(ic.psi_im)
    return {
        "bounce_height": bounce,
        "bounce_time": t_bounce,
        "bounce_above_rest": bounce - rest,
        "peak_roll": float(np.abs(eul[:, 0]).max()),
        "peak_pitch": float(np.abs(eul[:, 1]).max()),
        "impact_time": float(tr.t[i_hit]),
    }, tr


# ---- flight test ------------------------------------------------------------------------------
def _on_step(model: Model, t: np.ndarray) -> np.ndarray:
    """Command times snapped to the integration step: Simulator.run switches at the step nearest a command
    time but reads the command in force at that step's time, so a time between steps would be applied only
    at the next record boundary (record_dt would move the result)."""
    return np.round(np.asarray(t, dtype=float) / model.dt) * model.dt


def flight_commands(model: Model) -> Commands:
    """Flight-test rotor command: boost (rad/s) until t_boost, hold until t_off, then off; psi_IM fixed."""
    psi = scen(model, "flight_psi_im")
    tb, toff = scen(model, "flight_t_boost"), scen(model, "flight_t_off")
    return Commands(
        time_s=_on_step(model, [0.0, tb, toff]),
        rotor=np.array([scen(model, "flight_cmd_boost"), scen(model, "flight_cmd_hold"), 0.0]),
        psi=np.full(3, psi),
    )


def _flight_metrics(tr: Trajectory, t_off: float) -> dict[str, float]:
    alt = tr.altitude
    nc = tr.col("n_contact") > 0
    i_lift = _first_true(~nc)
    i_td = _first_true(nc, i_lift) if i_lift >= 0 else -1
    i_apex = int(np.argmax(alt))
    xy = tr.pos_I[:, :2] - tr.pos_I[0, :2]
    dist = np.hypot(xy[:, 0], xy[:, 1])
    i_off = min(int(np.searchsorted(tr.t, t_off - 1e-9)), len(tr.t) - 1)
    th, pw = tr.col("thrust"), tr.col("power")
    vb = tr.vel_B
    plateau = (tr.t >= t_off - 0.5) & (tr.t < t_off)
    return {
        "max_altitude": float(alt[i_apex]),
        "apex_time": float(tr.t[i_apex]),
        "dist_apex": float(dist[i_apex]),
        "dist_touchdown": float(dist[i_td]) if i_td > 0 else float("nan"),
        "x_touchdown": float(xy[i_td, 0]) if i_td > 0 else float("nan"),  # paper frame I, from the start
        "y_touchdown": float(xy[i_td, 1]) if i_td > 0 else float("nan"),
        "touchdown_time": float(tr.t[i_td]) if i_td > 0 else float("nan"),
        "dist_final": float(dist[-1]),
        "peak_rotor_speed": float(tr.rotor_speed.max()),
        "max_thrust": float(th.max()),
        "max_thrust_time": float(tr.t[int(np.argmax(th))]),
        "max_power": float(pw.max()),
        "max_power_time": float(tr.t[int(np.argmax(pw))]),
        "u_cut": float(vb[i_off, 0]),
        "w_cut": float(vb[i_off, 2]),
        "w_plateau": float(np.mean(vb[plateau, 2])) if plateau.any() else float("nan"),
        "charge": float(tr.a[-1, 2]),
    }


def run_flight_test(model: Model, record_dt: float = 0.002) -> tuple[dict[str, float], Trajectory]:
    """Flight-test hop from rest (Figs. 10-19): altitude, range, rotor speed, thrust, power, body velocities (SI)."""
    sim = settled(model, scen(model, "flight_psi_im"))
    tr = sim.run(flight_commands(model), scen(model, "flight_t_end"), record_dt=record_dt)
    return _flight_metrics(tr, scen(model, "flight_t_off")), tr


# ---- launch angle, hops, battery, trade study -------------------------------------------------
def settled(model: Model, psi_im: float) -> Simulator:
    """A simulator at rest on the cushion with the mass at psi_IM (rad), t = 0: the settled start every ground run
    of the model takes (run.settled_state: the simulator's own settling, cached per rest pose)."""
    sim = Simulator(model, settle=False)
    sim.set_state(*settled_state(model, psi_im))
    return sim


def tilt_at_rest(model: Model, psi_im: float) -> float:
    """Tilt of the body axis from the vertical (rad) settled at rest with the mass at psi_IM (rad)."""
    x, _ = settled(model, psi_im).state()
    return float(body_tilt(x[3], x[4]))


def run_launch_angle(model: Model) -> float:
    """H0 launch angle (rad): mean resting tilt over the psi_IM of scenarios.h0_psi_im."""
    return float(np.mean([tilt_at_rest(model, float(p)) for p in np.atleast_1d(scen(model, "h0_psi_im"))]))


def hop_commands(model: Model, rotor: float, psi_im: float, width: float) -> Commands:
    """A hop pulse (section V: rotor speed "ramped up to" ``rotor`` rad/s for ``width`` s), then off.

    The ramp is piecewise constant: from scenarios.hop_ramp_times[i] on, the command is
    scenarios.hop_ramp_levels[i] x ``rotor`` (the last level is 1); steps past the width are dropped.
    """
    times = np.atleast_1d(np.asarray(scen(model, "hop_ramp_times"), dtype=float))
    levels = np.atleast_1d(np.asarray(scen(model, "hop_ramp_levels"), dtype=float))
    if times.shape != levels.shape or times[0] != 0.0 or np.any(np.diff(times) <= 0) or np.any(levels <= 0):
        raise UserError(
            "scenarios.hop_ramp_times must start at 0 and increase, with one positive hop_ramp_levels entry per time"
        )
    keep = times < width
    t = _on_step(model, np.append(times[keep], width))
    return Commands(time_s=t, rotor=np.append(levels[keep] * rotor, 0.0), psi=np.full(len(t), psi_im))


def run_hop(
    model: Model,
    rotor: float,
    psi_im: float,
    width: float,
    t_end: float,
    record_dt: float = 0.002,
    init: InitialCondition | None = None,
) -> tuple[dict[str, float], Trajectory]:
    """One hop from rest: a rotor pulse (rad/s, s; ramp of hop_commands) with the mass held at psi_IM (rad).

    With ``init`` the pulse starts from that state instead (e.g. released in the air) rather than settled at rest.
    """
    sim = settled(model, psi_im) if init is None else Simulator(model, init=init)
    tr = sim.run(hop_commands(model, rotor, psi_im, width), t_end, record_dt=record_dt)
    return _flight_metrics(tr, width), tr


def run_hop_sequence(
    model: Model, record_dt: float = 0.002, which: Sequence[int] = (0, 1, 2, 3), quiet: bool = True
) -> list[tuple[dict[str, float], Trajectory]]:
    """The four hops of Fig. 20, each from rest; per hop the metrics (SI) incl. battery hops and range."""
    cap = float(model.params.get("rotor.battery_capacity"))
    out = []
    speeds, psis = scen(model, "hop_rotor_speeds"), scen(model, "hop_psi_im")
    for i in which:
        _log(f"hop {i + 1}: {speeds[i] / RPM:.0f} rpm, psi_IM {np.degrees(psis[i]):.0f} deg", quiet)
        m, tr = run_hop(
            model, float(speeds[i]), float(psis[i]), scen(model, "hop_pulse_width"), scen(model, "hop_t_end"), record_dt
        )
        m["hops"] = cap / m["charge"] if m["charge"] > 0 else float("nan")
        m["battery_range"] = m["hops"] * m["dist_apex"]  # B5-B8 use the H5-H8 distance (at apex)
        m["battery_range_touchdown"] = m["hops"] * m["dist_touchdown"]
        out.append((m, tr))
    return out


def run_trade_study(
    model: Model, rotor: float | None = None, width: float | None = None, record_dt: float = 0.01
) -> tuple[dict[str, float], Trajectory]:
    """Fig. 21 point: max altitude (m) of a long pulse (rad/s, s) from rest."""
    rotor = scen(model, "trade_rotor_speed") if rotor is None else rotor
    width = scen(model, "trade_pulse_width") if width is None else width
    t_end = max(scen(model, "trade_t_end"), width + 3.0)
    return run_hop(model, rotor, scen(model, "trade_psi_im"), width, t_end, record_dt)


# ---- the table --------------------------------------------------------------------------------
@dataclass
class Row:
    """One row of the reproduction table (values in the unit shown)."""

    id: str
    quantity: str
    unit: str
    paper: float
    project: float
    extra: dict[str, float] = field(default_factory=dict)  # e.g. H5-H8/B5-B8 "at_touchdown" (unit shown)

    @property
    def rel_error(self) -> float:
        """(project - paper) / |paper|."""
        return (self.project - self.paper) / abs(self.paper)

    @property
    def in_band(self) -> bool:
        """Within the BAND of the paper value."""
        return bool(np.isfinite(self.project) and abs(self.rel_error) <= BAND)

    @property
    def reason(self) -> str | None:
        """Why the row is out of band (REASONS), None when in band."""
        if self.in_band:
            return None
        return REASONS.get(self.id, UNEXPECTED)

    def as_dict(self) -> dict[str, Any]:
        """The JSON row of `rotochute reproduce --json`; an out-of-band row adds "note" (its reason)."""
        d = {
            "id": self.id,
            "quantity": self.quantity,
            "unit": self.unit,
            "paper": self.paper,
            "project": None if not np.isfinite(self.project) else round(float(self.project), 6),
            "rel_error": None if not np.isfinite(self.project) else round(float(self.rel_error), 6),
        }
        if not self.in_band:
            d["note"] = self.reason
        d.update({k: round(float(v), 6) for k, v in self.extra.items()})
        return d


def _group(rid: str) -> str:
    return "launch" if rid == "H0" else {"D": "drop", "F": "flight", "H": "hops", "B": "hops", "T": "trade"}[rid[0]]


def compute(
    model: Model, ids: Sequence[str] | None = None, record_dt: float = 0.002, quiet: bool = False
) -> tuple[list[Row], dict[str, Any]]:
    """Run the scenarios the rows need; the rows (paper units) and the raw results (SI, trajectories)."""
    ids = list(TARGETS) if ids is None else list(ids)
    bad = [i for i in ids if i not in TARGETS]
    if bad:
        raise UserError(f"unknown row id(s) {', '.join(bad)} (known: {', '.join(TARGETS)})")
    groups = {_group(i) for i in ids}
    res: dict[str, Any] = {}
    vals: dict[str, float] = {}
    touchdown: dict[str, float] = {}  # H5-H8 and B5-B8 read at touchdown instead of the apex
    t0 = time.time()
    if "drop" in groups:
        _log("drop test", quiet)
        d, tr = run_drop_test(model, record_dt)
        res["drop"] = (d, tr)
        vals.update(D1=d["bounce_height"], D2=d["peak_roll"], D3=d["peak_pitch"])
    if "flight" in groups:
        _log("flight test", quiet)
        f, tr = run_flight_test(model, record_dt)
        res["flight"] = (f, tr)
        vals.update(
            F1=f["max_altitude"],
            F2=f["dist_touchdown"],
            F3=f["peak_rotor_speed"],
            F4=f["max_thrust"],
            F5=f["max_power"],
            F6=f["u_cut"],
            F7=f["w_plateau"],
        )
    if "launch" in groups:
        _log("launch angle", quiet)
        vals["H0"] = run_launch_angle(model)
        res["launch"] = {float(np.degrees(p)): tilt_at_rest(model, float(p)) for p in scen(model, "hop_psi_im")}
    if "hops" in groups:
        which = sorted({(int(i[1]) - 1) % 4 for i in ids if i[0] in "HB" and i != "H0"})
        hops = run_hop_sequence(model, record_dt, which, quiet)
        res["hops"] = dict(zip(which, hops))
        for k, (h, _) in zip(which, hops):
            vals[f"H{k + 1}"] = h["max_altitude"]
            vals[f"H{k + 5}"] = h["dist_apex"]
            vals[f"B{k + 1}"] = h["hops"]
            vals[f"B{k + 5}"] = h["battery_range"]
            touchdown[f"H{k + 5}"] = h["dist_touchdown"]
            touchdown[f"B{k + 5}"] = h["battery_range_touchdown"]
    if "trade" in groups:
        _log("trade study (10 s pulse)", quiet)
        t, tr = run_trade_study(model, record_dt=max(record_dt, 0.01))
        res["trade"] = (t, tr)
        vals["T1"] = t["max_altitude"]
    _log(f"done in {time.time() - t0:.1f} s", quiet)
    rows = []
    for i in ids:
        q, unit, paper, _ = TARGETS[i]
        extra = {"at_touchdown": touchdown[i] * SHOW[unit]} if i in touchdown else {}
        rows.append(Row(i, q, unit, paper, vals[i] * SHOW[unit], extra))
    return rows, res


def format_table(rows: Sequence[Row]) -> str:
    """The text table: id, quantity, unit, paper, project, relative difference, within the 15 % band;
    then one line per out-of-band row with its reason."""
    lines = [f"{'id':<4}{'quantity':<52}{'unit':<6}{'paper':>10}{'project':>11}{'rel.diff':>10}  band", "-" * 99]
    for r in rows:
        ok = "ok" if r.in_band else "OUT"
        lines.append(
            f"{r.id:<4}{r.quantity:<52}{r.unit:<6}{r.paper:>10.4g}{r.project:>11.4g}{100 * r.rel_error:>+9.1f}%  {ok}"
        )
    n_ok = sum(1 for r in rows if r.in_band)
    lines.append(f"{n_ok}/{len(rows)} rows within {BAND:.0%} of the paper")
    td = [r for r in rows if "at_touchdown" in r.extra]
    if td:
        lines.append(
            "read at touchdown instead of the apex: "
            + ", ".join(f"{r.id} {r.extra['at_touchdown']:.4g} {r.unit}" for r in td)
        )
    lines += [f"{r.id} out: {r.reason}" for r in rows if not r.in_band]
    return "\n".join(lines)


def write_report(out_dir: Path, rows: Sequence[Row], res: dict[str, Any]) -> None:
    """Analogues of Figs. 6-21 as PNG plus index.html with the table (paper units in the labels)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    figs: list[tuple[str, str]] = []

    def save(name: str, title: str, fig) -> None:
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=90)
        plt.close(fig)
        figs.append((name, title))

    def ts(tr: Trajectory, y: np.ndarray, ylabel: str, name: str, title: str) -> None:
        fig, ax = plt.subplots(figsize=(5, 3.2))
        ax.plot(tr.t, y, "--")
        ax.set_xlabel("time (s)"), ax.set_ylabel(ylabel), ax.set_title(title), ax.grid(alpha=0.3)
        save(name, title, fig)

    if "drop" in res:
        _, tr = res["drop"]
        ts(tr, tr.altitude * 100, "altitude (cm)", "fig06_drop_altitude.png", "Fig. 6 drop test altitude")
        fig, ax = plt.subplots(figsize=(5, 3.2))
        ax.plot(tr.pos_I[:, 0] * 100, tr.pos_I[:, 1] * 100, "--")
        ax.set_xlabel("range (cm)"), ax.set_ylabel("cross range (cm)"), ax.set_title("Fig. 7 drop test")
        save("fig07_drop_ground_track.png", "Fig. 7 drop test cross range vs range", fig)
        ts(tr, np.degrees(tr.euler[:, 0]), "roll (deg)", "fig08_drop_roll.png", "Fig. 8 drop test roll")
        ts(tr, np.degrees(tr.euler[:, 1]), "pitch (deg)", "fig09_drop_pitch.png", "Fig. 9 drop test pitch")
    if "flight" in res:
        _, tr = res["flight"]
        fig = plt.figure(figsize=(5, 4))
        ax = fig.add_subplot(projection="3d")
        ax.plot(tr.pos_I[:, 0], tr.pos_I[:, 1], tr.altitude, "--")
        ax.set_xlabel("range (m)"), ax.set_ylabel("cross range (m)"), ax.set_zlabel("altitude (m)")
        save("fig10_flight_3d.png", "Fig. 10 flight test altitude vs cross range vs range", fig)
        ts(tr, tr.pos_I[:, 0], "range (m)", "fig11_flight_range.png", "Fig. 11 flight test range")
        ts(tr, tr.pos_I[:, 1], "cross range (m)", "fig12_flight_cross_range.png", "Fig. 12 flight test cross range")
        ts(tr, tr.altitude, "altitude (m)", "fig13_flight_altitude.png", "Fig. 13 flight test altitude")
        ts(tr, np.degrees(tr.euler[:, 1]), "pitch (deg)", "fig14_flight_pitch.png", "Fig. 14 flight test pitch")
        ts(tr, tr.vel_B[:, 0], "u (m/s)", "fig15_flight_u.png", "Fig. 15 flight test forward velocity u (body)")
        ts(tr, tr.vel_B[:, 2], "w (m/s)", "fig16_flight_w.png", "Fig. 16 flight test vertical velocity w (body, down)")
        ts(tr, tr.rotor_speed / RPM, "rotor speed (rpm)", "fig17_flight_rotor.png", "Fig. 17 flight test rotor speed")
        ts(tr, tr.col("thrust"), "thrust (N)", "fig18_flight_thrust.png", "Fig. 18 flight test thrust")
        ts(tr, tr.col("power"), "power (W)", "fig19_flight_power.png", "Fig. 19 flight test power")
    if "hops" in res:
        fig = plt.figure(figsize=(5, 4))
        ax = fig.add_subplot(projection="3d")
        start = np.zeros(2)
        for k, (_h, tr) in sorted(res["hops"].items()):  # hops chained: each starts where the last landed
            xy = tr.pos_I[:, :2] - tr.pos_I[0, :2] + start
            ax.plot(xy[:, 0], xy[:, 1], tr.altitude, label=f"hop {k + 1}")
            start = xy[-1]
        ax.set_xlabel("range (m)"), ax.set_ylabel("cross range (m)"), ax.set_zlabel("altitude (m)"), ax.legend()
        save("fig20_hop_sequence.png", "Fig. 20 hop sequence", fig)
    if "trade" in res:
        model = res["model"]
        fig, ax = plt.subplots(figsize=(5, 3.2))
        speeds = np.array([2800.0, 3200.0, 3600.0, 4000.0]) * RPM
        for w in (1.0, 2.0, 5.0, 10.0):
            alts = [run_trade_study(model, s, w, record_dt=0.02)[0]["max_altitude"] for s in speeds]
            ax.plot(speeds / RPM, alts, "o--", label=f"w_p = {w:g} s")
        ax.set_xlabel("rotor speed (rpm)"), ax.set_ylabel("max altitude (m)"), ax.legend(), ax.grid(alpha=0.3)
        save("fig21_trade_study.png", "Fig. 21 altitude vs rotor speed for various pulse widths", fig)
    body = "".join(f'<h3>{t}</h3><img src="{n}">\n' for n, t in figs)
    out_rows = [r for r in rows if not r.in_band]
    reasons = (
        (
            "<h2>Rows outside the band, and why</h2><ul>\n"
            + "".join(
                f"<li><b>{r.id}</b> ({html.escape(r.quantity)}, {100 * r.rel_error:+.1f} %): "
                f"{html.escape(r.reason or '')}</li>\n"
                for r in out_rows
            )
            + "</ul>\n"
        )
        if out_rows
        else ""
    )
    (out_dir / "index.html").write_text(
        "<html><head><meta charset='utf-8'><title>rotochute reproduce</title></head><body>"
        "<h1>Paper vs project</h1><pre>"
        + html.escape(format_table(rows))
        + "</pre>\n"
        + reasons
        + body
        + "</body></html>\n"
    )
