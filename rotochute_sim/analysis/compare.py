"""The model against measured trials, per channel and per flight phase (``rotochute compare``).

For each trial the model is replayed (rotochute_sim.analysis.replay: measured states from the
estimator, phases, restarts under a named policy, the simulated run, the errors); this module
pools the replays into a :class:`Comparison`, adds the errors against truth.csv for simulated
trials, and formats the table. The command-line glue is rotochute_sim.cli.compare.

Data structures (for reports): :class:`Comparison` holds the per-trial replays
(:class:`rotochute_sim.analysis.replay.Replay`: time, measured and simulated series by
channel, phase codes, validity masks, the starts used) and pools :class:`ErrorStats` by
channel and phase; :meth:`Comparison.to_json` is what ``--json`` prints.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rotochute_sim.analysis.channels import CHANNEL, CHANNELS, ChannelInfo, ErrorStats, num, pool
from rotochute_sim.analysis.phases import (
    CONTACT_MARGIN_M,
    MIN_PHASE_S,
    PHASE_CODES,
    PHASE_TEXT,
    PHASES,
    REST_RATE_DEG_S,
    REST_SPEED_M_S,
    lowest_point_altitude,
    phase_labels,
)
from rotochute_sim.analysis.replay import (
    Replay,
    ReplayError,
    Start,
    error_summary,
    error_text,
    position_attitude_errors,
    replay,
)
from rotochute_sim.model.frames import wrap_angle
from rotochute_sim.model.vehicle import Model
from rotochute_sim.trials.format import Trial

if TYPE_CHECKING:  # pragma: no cover - pandas and matplotlib are imported only when a table or figure is asked for
    import pandas as pd
    from matplotlib.figure import Figure


__all__ = [
    "CHANNELS",
    "CHANNEL",
    "PHASES",
    "PHASE_CODES",
    "PHASE_TEXT",
    "ChannelInfo",
    "ErrorStats",
    "TrialComparison",
    "Comparison",
    "CompareError",
    "Start",
    "compare_trials",
    "compare_trial",
    "phase_labels",
    "lowest_point_altitude",
    "summary_text",
    "CONTACT_MARGIN_M",
    "REST_SPEED_M_S",
    "REST_RATE_DEG_S",
    "MIN_PHASE_S",
]

#: a trial compared with the model is its replay (the former name)
TrialComparison = Replay
#: a trial that cannot be compared (the former name of the replay's error)
CompareError = ReplayError


def _truth_channels(truth: dict[str, np.ndarray], t: np.ndarray) -> dict[str, np.ndarray]:
    """truth.csv columns (world frame) as channels (paper frame, CHANNELS units) at times t (s)."""
    tt = truth["time_s"]

    def ip(k):
        return np.interp(t, tt, truth[k])

    out = {
        "x_mm": ip("x_m") * 1e3,
        "y_mm": -ip("y_m") * 1e3,  # world Y = -paper y
        "altitude_mm": ip("z_m") * 1e3,
        "roll_deg": ip("roll_deg"),
        "pitch_deg": ip("pitch_deg"),
        "yaw_deg": wrap_angle(np.interp(t, tt, np.degrees(np.unwrap(np.radians(truth["yaw_deg"])))), 180.0),
        "rotor_speed_rpm": ip("rotor_speed_rpm"),
    }
    for k in ("u_m_s", "v_m_s", "w_m_s", "p_deg_s", "q_deg_s", "r_deg_s"):
        if k in truth:
            out[k] = ip(k)
    return out


def _add_truth(r: Replay, trial: Trial) -> None:
    """Errors of the estimate and of the replayed model against the truth a simulated trial carries."""
    truth = _truth_channels(trial.truth, r.t)
    r.truth = truth
    for label, series, mask in (("measured", r.measured, r.pose_valid), ("simulated", r.simulated, r.alive)):
        p, a = position_attitude_errors(series, truth, mask, r.t, r.phase, r.name)
        r.truth_errors[label] = {
            "rms_position_mm": num(p["all"].rms),
            "rms_attitude_deg": num(a["all"].rms),
            "peak_position_mm": num(p["all"].peak),
        }


def compare_trial(trial: Trial, model: Model, restart: str | bool = "hops") -> Replay:
    """Model vs one trial: its replay under a restart policy (errors per channel and phase), plus truth errors for simulated trials."""
    if isinstance(restart, bool):  # the former restart=True/False
        restart = "hops" if restart else "none"
    r = replay(model, trial, restart)
    if trial.truth is not None:
        _add_truth(r, trial)
    return r


@dataclass
class Comparison:
    """Model vs trials: the per-trial replays and pooled stats; channels[ch][phase|'all'], phases[phase] position/attitude."""

    trials: list[Replay]
    model_description: str = ""

    @property
    def restart(self) -> str:
        """The restart policy of the replays."""
        return error_summary(self.trials)["restart"]

    def channel_stats(self, channel: str, phase: str = "all") -> ErrorStats:
        """Pooled error statistics of one channel (CHANNELS unit) over all trials in one phase (or 'all')."""
        return pool(tc.errors[channel][phase] for tc in self.trials)

    def position_stats(self, phase: str = "all") -> ErrorStats:
        """Pooled 3-D position error length (mm) over all trials in one phase (or 'all')."""
        return pool(tc.position_error[phase] for tc in self.trials)

    def attitude_stats(self, phase: str = "all") -> ErrorStats:
        """Pooled Euler-angle errors (deg) over all trials in one phase (or 'all')."""
        return pool(tc.attitude_error[phase] for tc in self.trials)

    @property
    def rms_position_mm(self) -> float:
        """RMS length of the 3-D position error over all trials and samples, mm."""
        return self.position_stats().rms

    @property
    def rms_attitude_deg(self) -> float:
        """RMS of the roll, pitch and yaw errors pooled over all trials and samples, deg."""
        return self.attitude_stats().rms

    def worst(self, phase: str = "all") -> list[tuple[str, float]]:
        """Channels by RMS error relative to the channel's RMS over all phases (largest first), in one phase."""
        out = []
        for c in CHANNELS:
            s, ref = self.channel_stats(c.key, phase), self.channel_stats(c.key)
            if s.n and ref.rms > 0:
                out.append((c.key, s.rms / ref.rms))
        return sorted(out, key=lambda kv: -kv[1])

    def summary(self) -> str:
        """The text `rotochute compare` prints: per trial and overall error, then RMS and peak per channel and phase."""
        return summary_text(self)

    def to_dict(self) -> dict:
        """What `rotochute compare --json` prints (to_json)."""
        return self.to_json()

    def to_dataframe(self, table: str | None = None) -> pd.DataFrame:
        """A pandas DataFrame: 'series' (default; every sample of every trial, phase a column), 'channels' or 'trials'."""
        from rotochute_sim.analysis.tables import comparison_frame

        return comparison_frame(self, table)

    def plot(self, channels: Sequence[str] | None = None) -> Figure:
        """A matplotlib Figure: measured (solid) vs model (dashed) channels of each trial against time (s), phases shaded."""
        from rotochute_sim.analysis import plots

        return plots.comparison_figure(self.trials, channels or plots.DEFAULT_CHANNELS, self.model_description)

    def to_json(self) -> dict:
        """The --json document: restart, trials, overall, channels (by phase), phases (by channel)."""
        durations = {p: sum(tc.phase_durations()[p] for tc in self.trials) for p in PHASES}
        channels = {}
        for c in CHANNELS:
            d = {"label": c.label, "unit": c.unit, "group": c.group, **self.channel_stats(c.key).to_json()}
            d["by_phase"] = {p: self.channel_stats(c.key, p).to_json() for p in PHASES}
            channels[c.key] = d
        phases = {}
        for p in PHASES:
            pos, att = self.position_stats(p), self.attitude_stats(p)
            phases[p] = {
                "label": PHASE_TEXT[p],
                "duration_s": round(durations[p], 4),
                "n": pos.n,
                "rms_position_mm": num(pos.rms),
                "rms_attitude_deg": num(att.rms),
                "channels": {
                    c.key: {
                        "rms": num(self.channel_stats(c.key, p).rms),
                        "peak": num(self.channel_stats(c.key, p).peak if self.channel_stats(c.key, p).n else math.nan),
                    }
                    for c in CHANNELS
                },
            }
        pos, att = self.position_stats(), self.attitude_stats()
        overall = {
            "restart": self.restart,
            "rms_position_mm": num(pos.rms),
            "peak_position_mm": num(pos.peak),
            "rms_attitude_deg": num(att.rms),
            "peak_attitude_deg": num(att.peak),
            "n": pos.n,
            "diverged": [tc.name for tc in self.trials if tc.diverged],
        }
        return {
            "model": self.model_description,
            "restart": self.restart,
            "trials": [tc.to_json() for tc in self.trials],
            "overall": overall,
            "channels": channels,
            "phases": phases,
        }


def compare_trials(
    trials: Sequence[Trial], model: Model, progress: bool = False, restart: str | bool = "hops"
) -> Comparison:
    """Model vs each trial (replayed under the restart policy), pooled into a Comparison."""
    out = []
    for i, trial in enumerate(trials):
        if progress:
            print(
                f"rotochute compare: [{i + 1}/{len(trials)}] {trial.name} ({trial.duration:.2f} s) ...", file=sys.stderr
            )
        out.append(compare_trial(trial, model, restart=restart))
    effects = ", ".join(repr(e) for e in model.effects) or "no effects"
    return Comparison(out, model_description=f"paper model + {effects}")


def summary_text(comp: Comparison) -> str:
    """A plain-text table of the comparison: overall (with the restart policy), per phase, per channel RMS / peak."""
    lines = [f"model: {comp.model_description}"]
    for tc in comp.trials:
        lines.append(tc.summary())
    lines.append(f"overall: error {error_text(error_summary(comp.trials))}")
    head = f"{'channel':<18}{'unit':>6}{'all rms':>10}{'peak':>10}" + "".join(f"{p:>18}" for p in PHASES)
    lines.append(head)
    for c in CHANNELS:
        s = comp.channel_stats(c.key)
        row = f"{c.key:<18}{c.unit:>6}{s.rms:>10.3g}{(s.peak if s.n else math.nan):>10.3g}"
        row += "".join(f"{comp.channel_stats(c.key, p).rms:>18.3g}" for p in PHASES)
        lines.append(row)
    return "\n".join(lines)
