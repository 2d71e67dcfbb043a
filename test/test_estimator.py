"""Tests of rotochute_sim.sensing.estimator on synthetic markers made with markers.py at known motions."""

import math

import numpy as np
import pytest

from rotochute_sim.errors import TrialError
from rotochute_sim.model import frames as fr
from rotochute_sim.sensing.estimator import (
    StreamingEstimator,
    body_frame_from_markers,
    estimate_trial,
    pose_from_markers,
)
from rotochute_sim.sensing.markers import MarkerLayout, add_vicon_noise, marker_positions_world_batch
from rotochute_sim.trials.format import InternalMass, Trial, write_trial
from rotochute_sim.trials.load import load_trial

CG_F = np.array([-0.33, 0.0, 20.0]) * 1e-2  # Table 1, m
CG_FN = lambda psi, d: CG_F  # noqa: E731
LAYOUT = MarkerLayout.default()
RATE = 500.0


def motion(
    n,
    *,
    e0=(0.1, -0.2, 3.0),
    e_rate=(0.3, -0.2, 1.5),
    p0=(0.5, -0.3, -0.4),
    v=(0.4, 0.2, -0.6),
    spin=2540 * 2 * np.pi / 60,
    drop=(),
    jitter=0.0,
    seed=0,
):
    """Linear Euler angles and position (paper frame), constant rotor spin; returns t, euler, pos, phase."""
    rng = np.random.default_rng(seed)
    frame = np.delete(np.arange(n + len(drop)), list(drop))[:n]
    t = frame / RATE + rng.uniform(-jitter, jitter, n)
    e = np.asarray(e0) + np.outer(t, e_rate)
    pos = np.asarray(p0) + np.outer(t, v)
    return frame, t, e, pos, spin * t


def synth_trial(n=600, noise=0.0, seed=1, occ=None, **kw):
    frame, t, e, pos, phase = motion(n, seed=seed, **kw)
    m = marker_positions_world_batch(pos, fr.T_IB(e), CG_F, phase, LAYOUT)
    if noise:
        m = add_vicon_noise(m, noise, 0.0, np.random.default_rng(seed + 100))
    if occ is not None:
        occ(m)
    tr = Trial(
        name="synth",
        description="",
        frame_rate_hz=RATE,
        layout=LAYOUT,
        internal_mass=InternalMass(0.06, math.pi),
        frame=frame,
        time=t,
        markers=m,
        marker_names=LAYOUT.names,
        cmd_time=np.array([0.0]),
        rotor_cmd=np.array([0.0]),
        servo_cmd=np.array([math.pi]),
        source="synthetic",
    )
    return tr, e, pos


def ang_err(a, b):
    return (a - b + np.pi) % (2 * np.pi) - np.pi


def _finite(est):
    for k in ("pos_I", "euler", "vel_B", "omega_B", "rotor_speed", "T_IB"):
        assert np.all(np.isfinite(getattr(est, k))), k


# ---------------------------------------------------------------------------------- pose
def test_body_frame_from_markers_eqs_41_43_exact():
    rng = np.random.default_rng(3)
    e = np.column_stack([rng.uniform(-3, 3, 50), rng.uniform(-1.5, 1.5, 50), rng.uniform(-3, 3, 50)])
    T = fr.T_IB(e)
    m = marker_positions_world_batch(rng.normal(size=(50, 3)), T, CG_F, 0.0, LAYOUT)
    i1, i2, i3 = (LAYOUT.index(k) for k in ("g1", "g2", "g3"))
    np.testing.assert_allclose(body_frame_from_markers(m[:, i1], m[:, i2], m[:, i3]), T, atol=1e-12)
    np.testing.assert_allclose(body_frame_from_markers(m[0, i1], m[0, i2], m[0, i3]), T[0], atol=1e-12)


def test_body_frame_for_a_misaligned_layout():
    """Base markers turned 30 deg in yaw and tilted: Eqs. 41-43 give the marker frame, corrected by the layout."""
    R = fr.T_IB(np.array([0.2, 0.1, np.deg2rad(30)]))
    base = LAYOUT.base_F.copy()
    base[:3] = (R @ (base[:3] - [0, 0, 0.21]).T).T + [0, 0, 0.21]
    lay = MarkerLayout(LAYOUT.base_names, base, LAYOUT.rotor_radius, LAYOUT.rotor_wl).validated("test")
    T = fr.T_IB(np.array([0.5, -0.4, 2.0]))
    m = marker_positions_world_batch(np.zeros(3), T, CG_F, 0.0, lay)[0]
    g = [m[lay.index(k)] for k in ("g1", "g2", "g3")]
    np.testing.assert_allclose(body_frame_from_markers(*g, layout=lay), T, atol=1e-12)
    assert not np.allclose(body_frame_from_markers(*g), T, atol=1e-3)


@pytest.mark.parametrize("attitude", ["lsq", "paper"])
def test_euler_and_position_exact_without_noise(attitude):
    # yaw passes through +-180 deg, roll and pitch sweep 0.1 -> 0.46 / -0.2 -> -0.44 rad
    tr, e, pos = synth_trial(n=600, drop=(40, 41, 300), jitter=2e-5)
    est = estimate_trial(tr, CG_FN, attitude=attitude)
    assert est.valid.all() and not est.held.any()
    np.testing.assert_allclose(ang_err(est.euler, e), 0.0, atol=1e-10)
    np.testing.assert_allclose(est.pos_I, pos, atol=1e-12)
    assert np.all(np.abs(est.euler) <= np.pi)
    np.testing.assert_allclose(est.pos_world, fr.paper_to_world(pos), atol=1e-12)


def test_euler_and_position_with_half_mm_noise():
    tr, e, pos = synth_trial(n=3000, noise=5e-4, e_rate=(0.05, -0.03, 0.3))
    est = estimate_trial(tr, CG_FN)
    rms = np.degrees(np.sqrt(np.mean(ang_err(est.euler, e) ** 2, axis=0)))
    assert np.all(rms < 0.5), rms
    perr = np.sqrt(np.mean(np.sum((est.pos_I - pos) ** 2, axis=1)))
    assert perr < 1e-3, perr
    # the paper's three-marker Eqs. 41-43 are about twice as noisy (documented): still < 0.7 deg
    est_p = estimate_trial(tr, CG_FN, attitude="paper")
    rms_p = np.degrees(np.sqrt(np.mean(ang_err(est_p.euler, e) ** 2, axis=0)))
    assert np.all(rms_p < 0.7), rms_p
    assert np.sqrt(np.mean(np.sum((est_p.pos_I - pos) ** 2, axis=1))) < 1e-3


def test_mass_centre_follows_cg_F():
    """The CG is rebuilt from F with cg_F: moving cg_F by dx in body axes moves pos_I by T_IB dx."""
    tr, e, pos = synth_trial(n=50)
    shift = np.array([0.004, -0.002, 0.001])
    est = estimate_trial(tr, lambda psi, d: CG_F + shift)
    np.testing.assert_allclose(est.pos_I, pos + np.einsum("nij,j->ni", fr.T_IB(e), shift), atol=1e-12)


def test_default_cg_from_massprops_is_table1():
    pytest.importorskip("rotochute_sim.model.massprops")
    from rotochute_sim.sensing.estimator import default_cg_F_fn

    cg = default_cg_F_fn()(math.pi, 0.06)
    np.testing.assert_allclose(cg, CG_F, atol=1e-9)


# ---------------------------------------------------------------------------------- rates
def test_velocity_and_rates_of_linear_motion():
    """Constant inertial velocity and constant Euler rates: differences are exact (with gaps and jitter)."""
    v = np.array([0.4, 0.2, -0.6])
    e_rate = np.array([0.3, -0.2, 1.5])
    tr, e, pos = synth_trial(n=800, v=v, e_rate=e_rate, drop=(100, 101, 102, 500), jitter=3e-5)
    for centered in (True, False):
        est = estimate_trial(tr, CG_FN, centered=centered)
        T = fr.T_IB(e)
        k0 = 0 if centered else 1  # causal: no rate at the first sample
        np.testing.assert_allclose(est.vel_B[k0:], np.einsum("nji,j->ni", T, v)[k0:], atol=1e-8)  # Eq. 1
        np.testing.assert_allclose(est.omega_B[1:], fr.omega_from_euler_rates(e, e_rate)[1:], atol=1e-8)
        np.testing.assert_allclose(fr.euler_rates(est.euler, est.omega_B)[1:], np.tile(e_rate, (799, 1)), atol=1e-8)


def test_velocity_with_noise_is_smoothed():
    v = np.array([1.0, 0.0, -2.0])
    tr, e, pos = synth_trial(n=3000, noise=5e-4, v=v, e_rate=(0.0, 0.0, 0.0))
    est = estimate_trial(tr, CG_FN)
    err = est.vel_B - np.einsum("nji,j->ni", fr.T_IB(e), v)
    assert np.abs(err.mean(axis=0)).max() < 0.01
    assert np.sqrt(np.mean(err**2)) < 0.1  # m/s: 10-sample average of 2nd-order differences


@pytest.mark.parametrize("rpm", [2540.0, 9000.0, -1200.0])
def test_rotor_speed_constant_spin(rpm):
    """9000 rpm turns 1.9 rad a frame (beyond naive unwrapping with drops): predictive unwrapping copes."""
    w = rpm * 2 * np.pi / 60
    tr, _, _ = synth_trial(n=1000, spin=w, drop=(200, 600))
    est = estimate_trial(tr, CG_FN)
    assert est.rotor_valid.all()
    np.testing.assert_allclose(est.rotor_speed, w, rtol=1e-8)


def test_rotor_speed_with_one_rotor_marker_occluded_and_noise():
    w = 2540 * 2 * np.pi / 60

    def occ(m):
        m[100:300, LAYOUT.index("g4")] = np.nan
        m[500:700, LAYOUT.index("g5")] = np.nan

    tr, _, _ = synth_trial(n=1000, spin=w, occ=occ)
    est = estimate_trial(tr, CG_FN)
    assert est.rotor_valid.all()
    np.testing.assert_allclose(est.rotor_speed, w, rtol=1e-8)
    trn, _, _ = synth_trial(n=3000, spin=w, noise=5e-4, occ=occ)
    estn = estimate_trial(trn, CG_FN)
    assert abs(estn.rotor_speed.mean() - w) < 0.005 * w
    assert np.sqrt(np.mean((estn.rotor_speed - w) ** 2)) < 0.05 * w


# ---------------------------------------------------------------------------------- occlusion
def test_one_base_marker_occluded_uses_g6():
    def occ(m):
        m[100:200, LAYOUT.index("g1")] = np.nan
        m[300:350, LAYOUT.index("g2")] = np.nan

    tr, e, pos = synth_trial(n=400, occ=occ)
    est = estimate_trial(tr, CG_FN)
    assert est.valid.all()
    np.testing.assert_allclose(ang_err(est.euler, e), 0.0, atol=1e-9)
    np.testing.assert_allclose(est.pos_I, pos, atol=1e-9)


def test_two_base_markers_occluded_uses_shaft_centre():
    def occ(m):
        m[100:150, LAYOUT.index("g1")] = np.nan
        m[100:150, LAYOUT.index("g2")] = np.nan

    tr, e, pos = synth_trial(n=300, occ=occ)
    est = estimate_trial(tr, CG_FN)
    assert est.valid.all()
    np.testing.assert_allclose(ang_err(est.euler, e), 0.0, atol=1e-9)
    np.testing.assert_allclose(est.pos_I, pos, atol=1e-9)


@pytest.mark.parametrize("centered", [True, False])
def test_hold_and_recover_without_nan_or_jump(centered):
    v = np.array([0.4, 0.2, -0.6])

    def occ(m):
        m[200:260, LAYOUT.index("g1")] = np.nan
        m[200:260, LAYOUT.index("g2")] = np.nan
        m[200:260, LAYOUT.index("g6")] = np.nan
        m[200:230, LAYOUT.index("g4")] = np.nan

    tr, e, pos = synth_trial(n=500, v=v, occ=occ)
    est = estimate_trial(tr, CG_FN, centered=centered)
    _finite(est)
    assert not est.valid[200:260].any() and est.held[200:260].all()
    assert est.valid[:200].all() and est.valid[260:].all()
    # held: the last valid pose, no drift
    np.testing.assert_array_equal(est.pos_I[200:260], np.repeat(est.pos_I[199:200], 60, axis=0))
    np.testing.assert_array_equal(est.euler[200:260], np.repeat(est.euler[199:200], 60, axis=0))
    # recovered: exact again, and the step at recovery is the true motion over the gap
    np.testing.assert_allclose(est.pos_I[260:], pos[260:], atol=1e-12)
    step = np.linalg.norm(est.pos_I[260] - est.pos_I[259])
    assert step <= np.linalg.norm(pos[260] - pos[199]) + 1e-9
    # rates across the gap use real time stamps: no spike
    k0 = 0 if centered else 1
    np.testing.assert_allclose(est.vel_B[k0:], np.einsum("nji,j->ni", fr.T_IB(est.euler), v)[k0:], atol=1e-8)
    assert np.abs(est.rotor_speed[k0:] - 2540 * 2 * np.pi / 60).max() < 1e-6


def test_trial_starting_occluded_backfills_and_all_occluded_is_error():
    def occ(m):
        m[:20, :] = np.nan

    tr, e, pos = synth_trial(n=100, occ=occ)
    est = estimate_trial(tr, CG_FN)
    _finite(est)
    assert not est.valid[:20].any() and est.valid[20:].all()
    np.testing.assert_array_equal(est.pos_I[:20], np.repeat(est.pos_I[20:21], 20, axis=0))
    tr.markers[:] = np.nan
    with pytest.raises(TrialError, match="no frame has 3 visible non-collinear body markers"):
        estimate_trial(tr, CG_FN)


def test_pose_from_markers_flags_degenerate_frames():
    tr, _, _ = synth_trial(n=3)
    m = tr.markers.copy()
    m[1, [LAYOUT.index(k) for k in ("g1", "g2", "g4")]] = np.nan  # g3, g5, g6 left: not enough
    _, _, _, ok = pose_from_markers(m, LAYOUT, CG_F)
    assert ok.tolist() == [True, False, True]


# ---------------------------------------------------------------------------------- streaming
def _stream(tr, psi=math.pi, **kw):
    s = StreamingEstimator(tr.layout, CG_FN, **kw)
    return [s.update(t, m, psi) for t, m in zip(tr.time, tr.markers)]


def test_streaming_matches_offline_causal_exactly():
    def occ(m):
        m[150:170, :3] = np.nan
        m[300:310, LAYOUT.index("g5")] = np.nan
        m[400:450, LAYOUT.index("g2")] = np.nan

    tr, e, pos = synth_trial(n=600, noise=5e-4, occ=occ, drop=(50, 51), jitter=2e-5)
    off = estimate_trial(tr, CG_FN, centered=False)
    out = _stream(tr)
    for k in ("pos_I", "euler", "vel_B", "omega_B", "T_IB"):
        np.testing.assert_allclose(np.array([getattr(o, k) for o in out]), getattr(off, k), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose([o.rotor_speed for o in out], off.rotor_speed, rtol=1e-9, atol=1e-9)
    assert [o.valid for o in out] == off.valid.tolist()
    assert [o.held for o in out] == off.held.tolist()
    assert [o.rotor_valid for o in out] == off.rotor_valid.tolist()


def test_streaming_matches_offline_centered_on_linear_motion():
    tr, e, pos = synth_trial(n=300)
    off = estimate_trial(tr, CG_FN)
    out = _stream(tr)
    np.testing.assert_allclose(np.array([o.vel_B for o in out])[1:], off.vel_B[1:], atol=1e-8)
    np.testing.assert_allclose(np.array([o.omega_B for o in out])[1:], off.omega_B[1:], atol=1e-8)
    np.testing.assert_allclose([o.rotor_speed for o in out][1:], off.rotor_speed[1:], rtol=1e-8)
    q = out[10].quat_world
    np.testing.assert_allclose(fr.T_IB_from_quat_world(q), fr.T_IB(e[10]), atol=1e-10)


def test_streaming_no_nan_before_first_valid_and_input_checks():
    s = StreamingEstimator(LAYOUT, CG_FN)
    first = s.update(0.0, np.full((6, 3), np.nan))
    assert not first.valid and first.held
    assert np.all(np.isfinite(first.pos_I)) and np.all(np.isfinite(first.T_IB))
    with pytest.raises(ValueError, match="increase"):
        s.update(0.0, np.zeros((6, 3)))
    with pytest.raises(ValueError, match="shape"):
        s.update(1.0, np.zeros((5, 3)))
    tr, _, _ = synth_trial(n=5)
    m = tr.markers[0].copy()
    m[0] = np.inf  # treated as occluded, never propagated
    out = s.update(2.0, m)
    assert out.valid and np.all(np.isfinite(out.pos_I))


def test_streaming_uses_psi_im_for_the_mass_centre():
    calls = []

    def cg_fn(psi, d):
        calls.append((psi, d))
        return CG_F + [0.01 * math.cos(psi), 0.0, 0.0]

    tr, e, pos = synth_trial(n=3)
    s = StreamingEstimator(LAYOUT, cg_fn, d_im=0.05)
    a = s.update(tr.time[0], tr.markers[0], psi_im=math.pi)
    b = s.update(tr.time[1], tr.markers[1], psi_im=0.0)
    assert (math.pi, 0.05) in calls and (0.0, 0.05) in calls
    np.testing.assert_allclose(a.pos_I - pos[0], fr.T_IB(e[0]) @ [-0.01, 0, 0], atol=1e-12)
    np.testing.assert_allclose(b.pos_I - pos[1], fr.T_IB(e[1]) @ [0.01, 0, 0], atol=1e-12)


# ---------------------------------------------------------------------------------- files
def test_estimate_from_written_trial(tmp_path):
    tr, e, pos = synth_trial(n=400)
    back = load_trial(write_trial(tr, tmp_path / "t"))
    est = estimate_trial(back, CG_FN)
    np.testing.assert_allclose(ang_err(est.euler, e), 0.0, atol=2e-5)  # 0.001 mm rounding
    np.testing.assert_allclose(est.pos_I, pos, atol=2e-6)
