"""The reports' display logic: one number format, attitude without branch jumps, phases without flicker, views that round-trip."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rotochute_sim.analysis.compare import PHASE_CODES, PHASES
from rotochute_sim.reports.display import (
    DISPLAY_MIN_PHASE_S,
    continuous_euler,
    euler_near,
    phase_runs,
    unwrap_deg,
)
from rotochute_sim.reports.fmt import html_table, sig
from rotochute_sim.reports.page import Page
from rotochute_sim.reports.views import Step, TrialSeries, load_view, save_view


def _wrap(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def test_sig_three_figures_everywhere():
    """Every number carries 3 significant figures, whatever its size; no exponent in the usual range."""
    assert [sig(v) for v in (406.836, 0.7312, 9.996, 40712.0, -3.14159, 99.96, 0.001)] == [
        "407",
        "0.731",
        "10.0",
        "40700",
        "-3.14",
        "100",
        "0.00100",
    ]
    assert sig(float("nan")) == sig(None) == "\u2013" and sig(12) == "12"
    assert "<td>1.23</td>" in html_table(["a"], [[1.2345]])


def test_unwrap_deg_removes_360_jumps_keeps_gaps():
    """A yaw turning steadily through +-180 deg, as atan2 returns it, is drawn as the steady turn; NaN gaps stay."""
    true = np.linspace(-170.0, 560.0, 400)  # two turns and a bit, 1.8 deg per sample
    wrapped = _wrap(true)
    wrapped[100:110] = np.nan
    out = unwrap_deg(wrapped)
    ok = np.isfinite(wrapped)
    assert np.all(np.isnan(out[~ok]))
    np.testing.assert_allclose(out[ok], true[ok], atol=1e-9)
    assert np.nanmax(np.abs(np.diff(out))) < 20.0  # 10 samples missing: 19.8 deg across the gap


def _zyx(roll, pitch, yaw):
    return Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll]), degrees=True)


def test_continuous_euler_over_the_pole_same_attitude_no_jump():
    """A pitch-up through 90 deg: the returned (branch-flipping) Euler angles are drawn continuous and still mean the same attitude."""
    n = 300
    pitch_true = np.linspace(60.0, 120.0, n)  # over the pole: beyond 90 deg atan2 flips roll and yaw by 180
    rot = _zyx(np.full(n, 5.0), pitch_true, np.linspace(10.0, 30.0, n))
    eul = rot.as_euler("ZYX", degrees=True)[:, ::-1]  # (roll, pitch, yaw), pitch in [-90, 90]
    assert np.max(np.abs(np.diff(eul[:, 0]))) > 90.0  # the raw series jumps (what the issue saw as spikes)
    disp = continuous_euler(eul)
    assert np.max(np.abs(np.diff(disp, axis=0))) < 2.0  # 0.2 deg of pitch per sample: no jump left
    np.testing.assert_allclose(disp[:, 1], pitch_true, atol=1e-6)
    # the display angles are the same attitude as the input, sample by sample
    ang = (_zyx(*disp.T).inv() * rot).magnitude()
    assert np.max(np.degrees(ang)) < 1e-6


def test_euler_near_draws_the_model_beside_the_measurement():
    """A model's angles in the other equivalent form and another turn are drawn next to the measured display series."""
    n = 50
    ref = np.column_stack(
        [np.linspace(0, 10, n), np.linspace(80, 100, n), np.linspace(350, 370, n)]
    )  # continuous, yaw past 360
    model = ref + 1.0  # 1 deg off everywhere ...
    other = _wrap(
        np.column_stack([model[:, 0] + 180.0, 180.0 - model[:, 1], model[:, 2] + 180.0])
    )  # ... written as the other form
    drawn = euler_near(other, ref)
    np.testing.assert_allclose(drawn, model, atol=1e-9)
    far = np.column_stack([np.linspace(0, 300, n), np.full(n, 20.0), np.full(n, 5.0)])  # a model rolling away from ...
    drawn = euler_near(_wrap(far), np.zeros((n, 3)))  # ... a vehicle at rest: no jumps between the forms on the way
    np.testing.assert_allclose(drawn, far, atol=1e-9)
    # a model that went over the pole (drawn in the other form) and is restarted at the measured attitude at sample 30:
    over = np.where(
        np.arange(n)[:, None] < 30, np.array([180.0, 170.0, 180.0]), 0.0
    )  # = (0, 10, 0) before, (0, 0, 0) after
    drawn = euler_near(over, np.zeros((n, 3)), anchors=[30])
    np.testing.assert_allclose(drawn[30:], 0.0, atol=1e-9)  # drawn where the measurement is, not at (180, 180, 180)
    ref_gap = ref.copy()
    ref_gap[20:30] = np.nan  # no measurement: the model continues on its own, without a jump
    drawn = euler_near(other, ref_gap)
    assert np.max(np.abs(np.diff(drawn, axis=0))) < 2.0


def test_phase_runs_debounce_flicker_keeps_real_phases():
    """At rest, pose noise makes 1-3-frame 'contact' blips (the issue's 58 changes); shaded runs are the real phases only."""
    rate = 500.0
    t = np.arange(0, 4.0, 1 / rate)
    code = np.full(t.size, PHASE_CODES["resting"])
    code[(t >= 1.0) & (t < 1.5)] = PHASE_CODES["powered_flight"]
    code[(t >= 1.5) & (t < 1.9)] = PHASE_CODES["unpowered_flight"]
    code[(t >= 1.9) & (t < 2.1)] = PHASE_CODES["contact"]
    rng = np.random.default_rng(3)
    rest = np.flatnonzero(code == PHASE_CODES["resting"])
    for k in rng.choice(rest[:-5], 25, replace=False):  # 25 blips of 1-3 frames (2-6 ms)
        code[k : k + rng.integers(1, 4)] = PHASE_CODES["contact"]
    assert np.count_nonzero(np.diff(code)) > 40
    runs = phase_runs(t, code, PHASES)
    assert [n for _, _, n in runs] == ["resting", "powered_flight", "unpowered_flight", "contact", "resting"]
    edges = [a for a, _, _ in runs[1:]]
    np.testing.assert_allclose(edges, [1.0, 1.5, 1.9, 2.1], atol=0.01)
    assert all(b - a >= DISPLAY_MIN_PHASE_S for a, b, _ in runs)


def test_view_round_trip(tmp_path):
    """A view saved beside a page reads back equal: arrays, NaN, nested dicts."""
    ts = TrialSeries(
        "a",
        np.array([0.0, 0.1]),
        {"x_mm": np.array([1.0, np.nan])},
        {"before": {"x_mm": np.array([2.0, 3.0])}},
        np.array([0, 2]),
        list(PHASES),
    )
    back = load_view(save_view([ts, Step("s", 1.0, 2.0, {"a": (1.0, 2.0)})], tmp_path / "v.json.gz"))
    np.testing.assert_array_equal(back[0].measured["x_mm"], ts.measured["x_mm"])
    np.testing.assert_array_equal(back[0].phase, ts.phase)
    assert back[0].models["before"]["x_mm"].tolist() == [2.0, 3.0] and back[1].trials["a"] == [1.0, 2.0]


@pytest.mark.parametrize("n_figures", [0, 2])
def test_page_is_self_contained(tmp_path, n_figures):
    """Nothing loaded from elsewhere (no script src, no link, no remote image); plotly.js inline exactly once when there are figures."""
    from html.parser import HTMLParser

    import plotly.graph_objects as go

    page = Page("t")
    page.verdict("It works.")
    for _ in range(n_figures):
        page.figure(go.Figure(go.Scatter(x=[0, 1], y=[1, 2])))
    text = page.write(tmp_path).read_text()

    class Scan(HTMLParser):
        def __init__(self):
            super().__init__()
            self.external, self.scripts, self._in = [], [], False

        def handle_starttag(self, tag, attrs):
            d = dict(attrs)
            if tag in ("link", "iframe") or (tag in ("script", "img") and "src" in d):
                self.external.append((tag, d))
            if tag == "script":
                self._in, self._buf = True, []

        def handle_data(self, data):
            if self._in:
                self._buf.append(data)

        def handle_endtag(self, tag):
            if tag == "script" and self._in:
                self.scripts.append("".join(self._buf))
                self._in = False

    scan = Scan()
    scan.feed(text)
    assert scan.external == []
    libs = [s for s in scan.scripts if len(s) > 1_000_000]  # plotly.js is ~4.6 MB
    assert len(libs) == (1 if n_figures else 0)
    assert sum("Plotly.newPlot" in s for s in scan.scripts) == n_figures


def test_model_track_broken_at_restarts():
    """A restarted model's track has a gap before each restart (no line drawn back to the measured start)."""
    from rotochute_sim.reports.figures import broken

    t = np.arange(10) * 0.1
    ts = TrialSeries(
        "a", t, {"x_mm": t}, {"m": {"x_mm": t * 2}}, np.zeros(10, int), list(PHASES), restarts={"m": [0.5]}
    )
    y = broken(ts, "m", "x_mm")
    assert np.isnan(y[4]) and np.count_nonzero(np.isnan(y)) == 1
    y2 = broken(ts, "m", "x_mm", slice(None, None, 3))  # decimated to t = 0, 0.3, 0.6, 0.9: the gap before 0.6
    assert np.isnan(y2).tolist() == [False, True, False, False]


def test_plan_page_of_an_identify_plan_speaks_of_the_interval_not_of_a_separation(tmp_path):
    """plan --identify's report: what is identified, each flight's interval after it; no separation of explanations."""
    from rotochute_sim.reports import write_plan_report

    cmds = [{"time_s": 0.0, "rotor_speed_cmd_rpm": 0.0, "servo_cmd_deg": 180.0}]
    doc = {
        "mode": "parameters",
        "identify": ["hardening_cushion.k3", "contact.k1n"],
        "trials": [
            {
                "kind": "drop",
                "commands": cmds,
                "score": 1.1,
                "why": "it shrinks the joint 95 % interval",
                "predicted_separation_mm": None,
                "interval_shrink": 0.3318,
            },
        ],
    }
    html = write_plan_report(doc, tmp_path / "identify").read_text()
    assert "Identifying: hardening_cushion.k3, contact.k1n" in html and "joint interval after" in html
    assert "0.332" in html and "predicted separation" not in html and "Between: hardening" not in html
    doc = {"mode": "discriminate", "between": ["climb_inflow", "rotor.thrust_lin"], "trials": doc["trials"]}
    doc["trials"] = [{**doc["trials"][0], "predicted_separation_mm": 0.0}]
    html = write_plan_report(doc, tmp_path / "between").read_text()
    assert "Between: climb_inflow and rotor.thrust_lin" in html and "predicted separation 0 mm" in html


def test_diagnose_page_draws_what_the_trials_could_have_shown(tmp_path):
    """The visibility figure: one bar per effect left out with a bound, most visible first, red where the trials
    cannot show it at its typical size (share above 1), none for an effect they cannot show at any size; a page
    without visibility has no such section."""
    from rotochute_sim.reports import figures as F
    from rotochute_sim.reports.pages import diagnose_page
    from rotochute_sim.reports.views import DiagnosisView

    rows = [
        {"name": "hardening_cushion", "smallest_share": 2.5, "seen": False},
        {"name": "climb_inflow", "smallest_share": 0.05, "seen": True},
        {"name": "battery_sag", "smallest_share": None, "seen": False},  # moves nothing: no bound to draw
    ]
    bar = F.visibility_figure(rows).data[0]
    assert list(bar.y) == ["climb_inflow", "hardening_cushion"] and list(bar.x) == [0.05, 2.5]
    assert list(bar.marker.color) == [F.SEEN, F.UNSEEN]
    view = DiagnosisView("No candidate explains the residual.", None, [Step("model as given", 50.0, 3.0)], [], [], [])
    html = diagnose_page(view, tmp_path / "without").read_text()
    assert "What these trials could have shown" not in html
    view.visibility = rows
    html = diagnose_page(view, tmp_path / "with").read_text()
    assert "What these trials could have shown" in html
    assert (tmp_path / "with" / "visibility.png").stat().st_size > 0


def test_calibrate_page_gives_the_error_per_phase_before_and_after(tmp_path):
    """A calibration's page: the pooled errors and, per phase, position and attitude before -> after (the per-phase
    summaries calibrate reports)."""
    from types import SimpleNamespace

    from rotochute_sim.reports import write_calibrate_report

    def summary(pos, att, contact_att):
        phases = {"contact": {"rms_position_mm": 65.2, "rms_attitude_deg": contact_att, "n": 9}}
        return {"rms_position_mm": pos, "rms_attitude_deg": att, "per_phase": phases}

    cal = SimpleNamespace(
        names=["contact.mu"],
        values={"contact.mu": 0.5},
        sigma={"contact.mu": 0.1},
        ranges={"contact.mu": (0.5, 5.0)},
        at_bound=["contact.mu"],
        correlated=[],
        before=summary(195.7, 12.77, 18.09),
        after=summary(53.5, 19.76, 31.3),
        ci95=lambda: {"contact.mu": 0.196},
    )
    html = (write_calibrate_report(cal, tmp_path)).read_text()
    for cell in ("contact: position (mm RMS)", "contact: attitude (deg RMS)", "18.1", "31.3", "65.2"):
        assert cell in html, cell
    # and a figure of it: per phase, position and attitude, the model as given beside the fitted one
    assert "Where the error went, phase by phase" in html
    assert (tmp_path / "error_per_phase.png").stat().st_size > 0 and (tmp_path / "error_per_phase.svg").exists()


def test_the_phase_error_figure_draws_each_phase_before_and_after():
    """The per-phase figure: a bar per phase for the model as given and the fitted one, position left, attitude
    right, the values those of the summaries (a phase the fit lost: no bar, not a zero)."""
    from rotochute_sim.reports import figures as F

    pp = {
        "before": {
            "contact": {"rms_position_mm": 39.6, "rms_attitude_deg": 13.1},
            "powered_flight": {"rms_position_mm": 105.7, "rms_attitude_deg": 1.9},
        },
        "after": {"contact": {"rms_position_mm": 29.4, "rms_attitude_deg": 11.3}},
    }
    fig = F.phase_error_figure(pp)
    bars = {(t.xaxis, t.legendgroup): t for t in fig.data}
    assert list(bars["x", "before"].x) == ["contact", "powered flight"]
    assert list(bars["x", "before"].y) == [39.6, 105.7] and list(bars["x", "after"].y) == [29.4, None]
    assert list(bars["x2", "before"].y) == [13.1, 1.9] and list(bars["x2", "after"].y) == [11.3, None]
