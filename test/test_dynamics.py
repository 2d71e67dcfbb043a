"""Physics checks of the dynamic model against closed forms, conservation laws and independent computations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rotochute_sim.errors import ParamError
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.frames import T_IB
from rotochute_sim.model.massprops import mass_properties, point_inertia, table1
from rotochute_sim.model.params import load_params
from rotochute_sim.model.simulator import Commands, Simulator
from rotochute_sim.model.vehicle import InitialCondition, Model, build_model


def _model(*sets: str) -> Model:
    return build_model(sets=list(sets))


def test_paper_state_count_is_2690_with_223_cushion_vertices():
    m = _model("hull.use_cage=0")
    assert m.n_vertices == 223
    assert m.n_states == 2690
    sim = Simulator(m, init=InitialCondition(altitude=2.0))
    assert sim.x.shape == (2690,)


def test_free_fall_matches_closed_form():
    """No air, no contact: z(t) = z0 + g t^2 / 2 exactly (RK4 integrates a quadratic exactly)."""
    m = _model("environment.air_density=0")
    g = m.params.get("environment.gravity")
    sim = Simulator(m, init=InitialCondition(altitude=50.0, roll=0.2, pitch=-0.1, yaw=1.0, vx=1.0, vz=2.0))
    tr = sim.run(None, 2.0, record_dt=0.1)
    alt_expected = 50.0 + 2.0 * tr.t - 0.5 * g * tr.t**2
    np.testing.assert_allclose(tr.altitude, alt_expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tr.pos_I[:, 0], 1.0 * tr.t, atol=1e-9)
    np.testing.assert_allclose(tr.euler[-1], [0.2, -0.1, 1.0], atol=1e-12)  # no moment: attitude holds


def test_terminal_velocity_with_drag_alone():
    """Unpowered drag only: the fall speed tends to sqrt(2 m g / (rho S C_D))."""
    m = _model()
    P = m.params
    mass = P.get("vehicle.mass")
    v_t = np.sqrt(
        2
        * mass
        * P.get("environment.gravity")
        / (P.get("environment.air_density") * P.get("vehicle.ref_area") * P.get("vehicle.cd_unpowered"))
    )
    sim = Simulator(m, init=InitialCondition(altitude=500.0))
    tr = sim.run(None, 12.0, record_dt=0.5)
    speed = np.linalg.norm(T_IB(tr.euler[-1]) @ tr.vel_B[-1])
    assert speed == pytest.approx(v_t, rel=2e-3)
    assert 5.0 < v_t < 9.0  # sanity: a 91 g, 25 cm body falls at ~7 m/s


def _torque_free_model() -> Model:
    """No air, no weight; fixed RK4 steps (the step control has its own tests below)."""
    return _model("environment.air_density=0", "environment.gravity=1e-12", "integrator.adaptive=0")


@pytest.mark.parametrize("adaptive,tol", [(0, 5e-8), (1, 2e-6)], ids=["fixed", "step control"])
def test_torque_free_body_keeps_angular_momentum_and_energy(adaptive, tol):
    """Fixed RK4: drift (|w| dt)^4 |w| t; step control: its tolerances (1e-7 relative, 1e-6 rad) over ~75 steps."""
    m = _model("environment.air_density=0", "environment.gravity=1e-12", f"integrator.adaptive={adaptive}")
    sim = Simulator(m, init=InitialCondition(altitude=100.0, roll=0.3, pitch=0.2, p=0.8, q=-0.5, r=6.0))
    inertia = m.mass_properties(m.psi_im_ref).inertia
    tr = sim.run(None, 3.0, record_dt=0.01)
    H = np.array([T_IB(e) @ inertia @ w for e, w in zip(tr.euler, tr.omega_B)])
    E = 0.5 * np.einsum("ni,ij,nj->n", tr.omega_B, inertia, tr.omega_B)
    # RK4 drift ~ (|w| dt)^4 |w| t = (3e-3)^4 * 18 ~ 1.5e-9 of |H|; allow 30x for the Euler-angle round trip
    np.testing.assert_allclose(H, np.broadcast_to(H[0], H.shape), rtol=0, atol=tol * np.linalg.norm(H[0]))
    np.testing.assert_allclose(E, E[0], rtol=tol)
    assert np.ptp(tr.omega_B[:, 0]) > 0.1  # the products of inertia make it wobble: a real test


@pytest.mark.parametrize(
    "w0", [np.array([0.8, -0.5, 6.0]), np.array([0.3, 4.0, 0.5])], ids=["spin", "pitch-over through 90 deg"]
)
def test_attitude_matches_an_independent_rotation_integration(w0):
    """Attitude kinematics and Eq. 5 against a rotation-matrix integration of the same torque-free body (scipy).

    The second case tumbles through pitch +-90 deg, where Eq. 2 is singular: the
    integrator carries the attitude as a quaternion, so nothing breaks there.
    """
    m = _torque_free_model()
    e0 = np.array([0.3, 0.2, -0.4])
    sim = Simulator(
        m, init=InitialCondition(altitude=100.0, roll=e0[0], pitch=e0[1], yaw=e0[2], p=w0[0], q=w0[1], r=w0[2])
    )
    tr = sim.run(None, 2.0, record_dt=0.05)
    J = m.mass_properties(m.psi_im_ref).inertia
    Jinv = np.linalg.inv(J)

    def rhs(t, y):
        R = y[:9].reshape(3, 3)
        w = y[9:]
        W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        return np.concatenate([(R @ W).ravel(), Jinv @ (-np.cross(w, J @ w))])

    sol = solve_ivp(
        rhs, (0, tr.t[-1] + 1e-9), np.concatenate([T_IB(e0).ravel(), w0]), t_eval=tr.t, rtol=1e-11, atol=1e-12
    )
    for k in range(len(tr.t)):
        R_ref = sol.y[:9, k].reshape(3, 3)
        np.testing.assert_allclose(T_IB(tr.euler[k]), R_ref, atol=1e-7)
    assert "diverged" not in tr.meta
    if w0[1] > 1:
        assert np.abs(tr.euler[:, 1]).max() > np.radians(75)  # it went over, near the pole ...
        assert np.ptp(tr.euler[:, 0]) > np.radians(120)  # ... where roll and yaw swing round
        assert np.all(np.abs(tr.euler[:, 1]) <= np.pi / 2 + 1e-12)  # Euler angles as Eqs. 46-48 give them


def test_compiled_T_IB_is_orthonormal_and_matches_frames():
    rng = np.random.default_rng(1)
    for _ in range(50):
        e = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi])
        T = np.array(dyn.T_IB_elements(*e)).reshape(3, 3)
        np.testing.assert_allclose(T @ T.T, np.eye(3), atol=1e-13)
        assert np.linalg.det(T) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(T, T_IB(e), atol=1e-14)


def test_internal_mass_composition_reproduces_table1_and_parallel_axis():
    P = load_params()
    ref = table1(P)
    mp = mass_properties(P, np.pi, 0.06)
    assert mp.mass == pytest.approx(ref.mass, rel=1e-14)
    np.testing.assert_allclose(mp.cg_F, ref.cg_F, atol=1e-15)
    np.testing.assert_allclose(mp.inertia, ref.inertia, atol=1e-15)
    # moving the 6 g mass from 180 deg to 0 deg shifts the CG by m_im/m * 12 cm along I_B
    mp0 = mass_properties(P, 0.0, 0.06)
    assert mp0.cg_F[0] - mp.cg_F[0] == pytest.approx(0.006 / 0.0911 * 0.12, rel=1e-12)
    # independent: sum of point-mass parallel-axis terms about the new CG, from the bare body
    m_b = ref.mass - 0.006
    r_ref = np.array([-0.06, 0.0, 0.22])
    cg_b = (ref.mass * ref.cg_F - 0.006 * r_ref) / m_b
    I_b = ref.inertia - point_inertia(0.006, r_ref - ref.cg_F) - point_inertia(m_b, cg_b - ref.cg_F)
    r_new = np.array([0.0, 0.06, 0.22])  # psi = 90 deg
    cg_new = (m_b * cg_b + 0.006 * r_new) / ref.mass
    I_new = I_b + point_inertia(m_b, cg_b - cg_new) + point_inertia(0.006, r_new - cg_new)
    mp90 = mass_properties(P, np.pi / 2, 0.06)
    np.testing.assert_allclose(mp90.cg_F, cg_new, atol=1e-15)
    np.testing.assert_allclose(mp90.inertia, I_new, atol=1e-15)
    # and the compiled kernel agrees
    out = np.zeros(dyn.N_OUT)
    m = Model(P)
    dyn.mass_properties(m.prm, np.pi / 2, out)
    np.testing.assert_allclose(out[dyn.OUT_CG : dyn.OUT_CG + 3], cg_new, atol=1e-15)
    I_k = out[dyn.OUT_I : dyn.OUT_I + 6]
    np.testing.assert_allclose(
        I_k, [I_new[0, 0], I_new[0, 1], I_new[0, 2], I_new[1, 1], I_new[1, 2], I_new[2, 2]], atol=1e-15
    )


@pytest.fixture(scope="module")
def settled():
    m = _model()
    sim = Simulator(m)
    sim.advance(int(2.0 / sim.dt))  # 4.5 s on the cushion in all
    return m, sim


def test_resting_compression_matches_static_balance(settled):
    """At rest the normal springs (in series, k1 k2/(k1+k2) per vertex) carry the weight."""
    m, sim = settled
    x = sim.x
    mp = m.mass_properties(sim.a[dyn.A_PSI])
    depth = x[2] + (T_IB(x[3:6]) @ (m.verts - mp.cg_F).T)[2]
    k = m.params["contact"]
    k_series = k["k1n"] * k["k2n"] / (k["k1n"] + k["k2n"])
    weight = mp.mass * m.params.get("environment.gravity")
    assert np.sum(k_series * depth[depth > 0]) == pytest.approx(weight, rel=5e-3)
    assert np.abs(x[6:12]).max() < 5e-3  # at rest
    assert 5 < np.count_nonzero(depth > 0) < 223


def _one_vertex_contact(duz, dux, mu, s1n=2e-3, s2n=-3.5e-3):
    m = _model(f"contact.mu={mu}")
    x = np.zeros(m.n_states)
    verts = np.array([[0.0, 0.0, 0.0]])
    x[6], x[8] = dux, duz  # body = inertial at zero attitude, vertex at the CG: contact velocity = (u, 0, w)
    x[2] = 1e-3
    b = dyn.N_RIGID
    x[b + 2], x[b + 5] = s1n, s2n
    dx = np.zeros(m.n_states)
    out = np.zeros(dyn.N_OUT)
    dyn.mass_properties(m.prm, 0.0, out)
    T = np.array(dyn.T_IB_elements(0.0, 0.0, 0.0))
    fx, fy, fz, *_ = dyn.contact_load(
        x, verts, np.array([True]), m.prm, 0.0, 0.0, 0.0, T, dx, np.zeros(1), np.zeros(1), np.zeros((1, 3))
    )
    c = m.params["contact"]
    bn = (c["c2n"] * c["k1n"] * s1n - c["c1n"] * c["k2n"] * s2n + c["c1n"] * c["c2n"] * duz) / (c["c1n"] + c["c2n"])
    bt = c["c1t"] * c["c2t"] * dux / (c["c1t"] + c["c2t"])
    return fx, fz, bn, bt, dx


def test_stick_below_mu_and_slip_above():
    """Eqs. 25-34 at one vertex: stick F_t = -b_t when |b_t| <= mu |b_n|; slip |F_t| = mu |F_n| otherwise."""
    fx, fz, bn, bt, dx = _one_vertex_contact(duz=0.0, dux=0.2, mu=3.0)
    assert abs(bt) <= 3.0 * abs(bn)
    assert fz == pytest.approx(-bn)
    assert fx == pytest.approx(-bt)  # stick
    b = dyn.N_RIGID
    assert dx[b + 6] - dx[b + 9] == pytest.approx(0.2)  # Eq. 24: no slip, springs take all of Delta u_t
    fx, fz, bn, bt, dx = _one_vertex_contact(duz=0.0, dux=2.0, mu=0.1)
    assert abs(bt) > 0.1 * abs(bn)
    assert abs(fx) == pytest.approx(0.1 * abs(fz))  # slip at the friction cone
    assert np.sign(fx) == -np.sign(bt)
    assert dx[b + 6] - dx[b + 9] < 2.0  # slip Delta w_t takes part of the motion


def test_ground_never_pulls():
    fx, fz, bn, bt, dx = _one_vertex_contact(duz=-5.0, dux=0.0, mu=3.0, s1n=1e-4, s2n=-1e-4)
    assert bn < 0  # the dampers alone would pull the vertex down
    assert fz == 0.0


def test_self_rights_from_60_degrees():
    """Set down tipped 60 deg on the cage (touching, at rest): it rolls back onto its cushion."""
    m = _model()
    e = np.array([np.radians(60), 0.0, 0.0])
    cg = m.mass_properties(m.psi_im_ref).cg_F
    lowest = (T_IB(e) @ (m.verts - cg).T)[2].max()  # deepest vertex below the CG at that attitude
    sim = Simulator(m, init=InitialCondition(altitude=lowest + 1e-4, roll=e[0]))
    tr = sim.run(None, 8.0, record_dt=0.01)
    assert "diverged" not in tr.meta
    tilt = np.degrees(np.arccos(np.cos(tr.euler[:, 0]) * np.cos(tr.euler[:, 1])))
    assert tilt[tr.t < 1.0].min() < 5.0  # it swings upright ...
    assert tilt[tr.t > 6.0].max() < 15.0  # ... and stays near it, rocking out its energy
    sim.run(None, 8.01, record_dt=0.01)
    snap = sim.snapshot()
    on_cage = ~m.hull.is_cushion & (snap._contact[3] > 0)
    assert not on_cage.any()  # it rests on its cushion, not on the cage
    assert tr.altitude[-1] == pytest.approx(m.resting_altitude(), abs=0.01)


@pytest.mark.parametrize("roll,pitch", [(0.0, 0.0), (1.2, 0.3), (2.0, -0.5), (3.1, 0.2), (-2.5, 1.0)])
def test_never_falls_through_the_floor(roll, pitch):
    """Dropped at any attitude (upside down included) from 0.6 m: no vertex sinks more than 2 cm."""
    m = _model()
    sim = Simulator(m, init=InitialCondition(altitude=0.6, roll=roll, pitch=pitch, p=2.0))
    tr = sim.run(None, 2.5, record_dt=0.002)
    assert "diverged" not in tr.meta, tr.meta
    deepest = -tr.col("min_depth")[tr.col("n_contact") > 0]
    assert deepest.size and deepest.max() < 0.03  # soft carpet (120 N/m per vertex): cm, not through
    assert tr.altitude.min() > 0.02


def test_thrust_lifts_off_and_rotor_speed_follows_command():
    m = _model()
    sim = Simulator(m)
    cmd = 2800 * np.pi / 30
    tr = sim.run(Commands.pulse(cmd, 1.0), 1.0, record_dt=0.01)
    tau = m.params.get("rotor.motor_tau_up")
    i = np.searchsorted(tr.t, 0.5)
    assert tr.rotor_speed[i] == pytest.approx(cmd * (1 - np.exp(-tr.t[i] / tau)), rel=1e-3)  # first-order response
    assert tr.altitude[-1] > m.resting_altitude() + 0.1
    assert tr.a[-1, dyn.A_CHARGE] > 0


def test_current_limited_spin_up_follows_its_closed_form():
    """With an ESC current limit c (rotor.motor_inv_accel) dOmega/dt = r / (1 + c r), r = (W - Omega) / tau, so
    from rest t(Omega) = -tau ln(1 - Omega / W) + c Omega; the coast-down after the cut stays first-order."""
    c, w_cmd = 2e-3, 1500 * np.pi / 30  # below lift-off: the vehicle rests, only the motor moves
    m = _model(f"rotor.motor_inv_accel={c}", "integrator.adaptive=0")
    tau, tau_down = m.params.get("rotor.motor_tau_up"), m.params.get("rotor.motor_tau_down")
    tr = Simulator(m).run(Commands.pulse(w_cmd, 1.5), 2.0, record_dt=0.01)
    w, up = tr.rotor_speed, tr.t <= 1.5
    sel = up & (w > 0.05 * w_cmd) & (w < 0.98 * w_cmd)
    assert sel.sum() > 50
    # RK4 at 0.25 ms on this smooth law errs far below 1 us; without the limit it would run c Omega (up to 0.3 s) early
    np.testing.assert_allclose(tr.t[sel], -tau * np.log(1.0 - w[sel] / w_cmd) + c * w[sel], rtol=0, atol=1e-6)
    k0, down = np.searchsorted(tr.t, 1.5 + 1e-9), tr.t > 1.5 + 1e-9
    np.testing.assert_allclose(w[down], w[k0 - 1] * np.exp(-(tr.t[down] - tr.t[k0 - 1]) / tau_down), rtol=1e-6)


def test_command_between_steps_takes_effect_at_the_nearest_step_whatever_the_recording():
    """A command time that is not a multiple of dt must not wait for the next recording instant."""
    m = _model()
    cmd = Commands(np.array([0.0, 0.10026]), np.array([0.0, 300.0]), np.array([np.pi, np.pi]))
    fine = Simulator(m).run(cmd, 0.3, record_dt=m.dt)
    coarse = Simulator(m).run(cmd, 0.3, record_dt=0.05)
    i = np.searchsorted(fine.t, 0.3 - 1e-9)
    assert coarse.rotor_speed[-1] == pytest.approx(fine.rotor_speed[i], rel=1e-9)
    on = fine.t[np.argmax(fine.rotor_speed > 0)]
    assert on == pytest.approx(0.1005 + m.dt, abs=1e-9)  # acts from the step nearest 0.10026 s (0.1005 s) on


# ---- step control in flight -------------------------------------------------------------------


def test_dormand_prince_tableau_is_scipys():
    """The hand-written Dormand-Prince 5(4) tableau and continuous extension equal scipy's RK45."""
    from scipy.integrate import RK45

    np.testing.assert_allclose(dyn.DP_A, np.vstack([np.zeros(5), RK45.A[1:]]), rtol=1e-15, atol=0)
    np.testing.assert_allclose(dyn.DP_B, RK45.B, rtol=1e-15, atol=0)
    np.testing.assert_allclose(dyn.DP_E, RK45.E, rtol=1e-15, atol=0)
    np.testing.assert_allclose(dyn.DP_P, RK45.P, rtol=1e-15, atol=0)


def _logged(sim: Simulator) -> Simulator:
    sim.steplog = np.zeros((200000, 2))
    return sim


def _big_steps(sim: Simulator) -> np.ndarray:
    log = sim.steplog[sim.steplog[:, 1] > 0]
    return log


def test_step_control_flies_a_parabola_exactly_with_drag_off():
    """No air: the arc is a parabola, which Dormand-Prince integrates exactly, records from its continuous extension included."""
    m = _model("environment.air_density=0")
    g = m.params.get("environment.gravity")
    init = InitialCondition(altitude=3.0, roll=0.2, pitch=-0.1, vx=1.5, vy=-0.5, vz=4.0)  # no rotation: polynomial
    sim = _logged(Simulator(m, init=init))
    tr = sim.run(None, 0.9, record_dt=0.002)
    t = tr.t
    # quadratic in t: the method's error is rounding only (1e-12 m over ~25 steps)
    np.testing.assert_allclose(tr.altitude, 3.0 + 4.0 * t - 0.5 * g * t**2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tr.pos_I[:, 0], 1.5 * t, rtol=0, atol=1e-9)
    steps = _big_steps(sim)
    assert len(steps) and steps[:, 1].max() == sim.ctl[dyn.CTL_MAX_STEPS]  # it took the largest steps allowed


def test_step_control_matches_fixed_steps_within_its_tolerance_with_drag():
    """With drag the arc has no closed form: the step control stays within its tolerance of fixed 0.25 ms RK4 steps."""
    init = InitialCondition(altitude=3.0, vx=2.0, vz=5.0, roll=0.3, p=1.0, q=-2.0, r=8.0)
    sim = _logged(Simulator(_model(), init=init))
    tr = sim.run(Commands.constant(250.0, np.pi), 1.0, record_dt=0.002)
    ref = Simulator(_model("integrator.adaptive=0"), dt=2.5e-4, init=init).run(
        Commands.constant(250.0, np.pi), 1.0, record_dt=0.002
    )
    assert len(_big_steps(sim)) > 10
    # local tolerance 1e-6 m (+1e-7 relative) per step over ~30 steps, and the fixed steps' own error ~1e-8 m
    np.testing.assert_allclose(tr.pos_I, ref.pos_I, rtol=0, atol=3e-5)
    np.testing.assert_allclose(tr.vel_B, ref.vel_B, rtol=0, atol=3e-5)
    np.testing.assert_allclose(tr.rotor_speed, ref.rotor_speed, rtol=0, atol=1e-4)
    # mechanical energy bookkeeping: kinetic + potential falls by the drag work alone in both runs
    m = sim.model
    mp = m.mass_properties(m.psi_im_ref)
    e = 0.5 * mp.mass * np.sum(tr.vel_B**2, axis=1) + mp.mass * m.params.get("environment.gravity") * tr.altitude
    e_ref = 0.5 * mp.mass * np.sum(ref.vel_B**2, axis=1) + mp.mass * m.params.get("environment.gravity") * ref.altitude
    np.testing.assert_allclose(e, e_ref, rtol=0, atol=1e-5 * e_ref[0])


@pytest.mark.parametrize("roll,p", [(0.05, 0.0), (2.0, 3.0)], ids=["upright", "tumbling"])
def test_contact_never_starts_inside_a_big_step(roll, p):
    """Dropped from 1.5 m: the big steps stop before the lowest vertex reaches the ground; the landing is the fixed-step one."""
    from bench.convergence import clearance

    init = InitialCondition(altitude=1.5, roll=roll, p=p, vx=0.5)
    sim = _logged(Simulator(_model(), init=init))
    tr = sim.run(None, 1.2, record_dt=0.0005)
    fine_model = _model("integrator.adaptive=0")
    fine = Simulator(fine_model, dt=2.5e-4, init=init).run(None, 1.2, record_dt=2.5e-4)
    c = clearance(fine_model, fine)
    steps = _big_steps(sim)
    assert len(steps) > 5
    first_contact = fine.t[np.argmax(c <= 0.0)]
    for s0, n in steps:
        t0, t1 = s0 * sim.dt, (s0 + n) * sim.dt
        inside = (fine.t >= t0 - 1e-12) & (fine.t <= t1 + 1e-12)
        assert c[inside].min() > 0.0, f"a big step {t0:.4f}-{t1:.4f} s touches the ground"
        assert t0 > first_contact or t1 < first_contact
    # after the big steps the fixed 0.5 ms steps take the impact: the same bounce as fixed steps throughout
    fixed = Simulator(_model("integrator.adaptive=0"), init=init).run(None, 1.2, record_dt=0.0005)
    np.testing.assert_allclose(tr.pos_I, fixed.pos_I, rtol=0, atol=1e-5)
    assert np.array_equal(tr.col("n_contact") > 0, fixed.col("n_contact") > 0)


def test_step_control_lands_on_command_changes_and_records():
    """A command change between records, off the record grid: big steps end on it; records equal the fixed-step ones."""
    init = InitialCondition(altitude=4.0, vz=1.0)
    cmd = Commands(np.array([0.0, 0.2013, 0.5507]), np.array([0.0, 300.0, 120.0]), np.array([np.pi, 2.5, 2.5]))
    sim = _logged(Simulator(_model(), init=init))
    tr = sim.run(cmd, 0.9, record_dt=0.01)
    fixed = Simulator(_model("integrator.adaptive=0"), init=init).run(cmd, 0.9, record_dt=0.01)
    change_steps = np.rint(cmd.time_s / sim.dt).astype(int)
    for s0, n in _big_steps(sim):
        assert not np.any((change_steps > s0) & (change_steps < s0 + n)), "a big step crossed a command change"
    np.testing.assert_allclose(tr.t, fixed.t, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(tr.rotor_cmd, fixed.rotor_cmd)
    np.testing.assert_array_equal(tr.psi_cmd, fixed.psi_cmd)
    np.testing.assert_allclose(tr.x, fixed.x, rtol=0, atol=2e-5)
    np.testing.assert_allclose(tr.col("thrust"), fixed.col("thrust"), rtol=0, atol=1e-5)


def test_rest_pose_is_found_at_the_models_step_whatever_the_runs_step():
    """The settled start is an initial condition: the same state for a run at 0.25 ms as at the model's 0.5 ms."""
    m = _model("integrator.adaptive=0")
    own, fine = Simulator(m), Simulator(m, dt=m.dt / 2)
    assert fine.dt == m.dt / 2
    np.testing.assert_array_equal(fine.x, own.x)
    np.testing.assert_array_equal(fine.a, own.a)
    # the 0.25 ms run then steps at 0.25 ms: one of its steps is half the model's
    own.advance(1)
    fine.advance(1)
    assert fine.t == pytest.approx(own.t / 2)


def test_hop_from_rest_converges_with_the_step_launch_flight_and_touchdown():
    """A 3200 rpm hop off the cushion (launch transient, step control in flight, touchdown): the 0.5 ms answer is the 0.125 ms one.

    RK4's error falls as dt^4 where the motion is smooth; the contact's stick/slip switches make
    it less regular, but at 1 ms the touchdown point moves only ~5 um from the 0.5 ms one
    (bench/convergence.py). 50 um at apex and touchdown (20x below the issue's 1 mm target)
    fails if the launch or the switch to and from the big steps lost accuracy: before the rest
    pose was found at the model's step the same comparison was 5-7 mm apart.
    """
    from bench.convergence import hop_3200

    apex, point, t_td, n_big = hop_3200(True, 5e-4)
    apex_f, point_f, t_td_f, _ = hop_3200(False, 1.25e-4)
    assert n_big > 20  # the flight went through the big steps
    assert 1.5 < apex < 2.5 and np.linalg.norm(point) > 0.5  # a real hop, tilted by the internal mass
    assert abs(apex - apex_f) < 5e-5
    assert np.linalg.norm(point - point_f) < 5e-5
    assert abs(t_td - t_td_f) < 1e-4  # records every 0.5 ms: the touchdown time within a fifth of one


@pytest.mark.parametrize("phi,theta", [(0.25, 0.1), (-0.4, 0.3), (0.1, -0.5)])
def test_the_inertial_rotor_lag_holds_the_rotor_still_while_the_body_turns_about_its_shaft(phi, theta):
    """A body turning about its own tilted shaft (p = q = 0) leaves the shaft still in inertial space, but its Euler
    roll and pitch change (Eq. 2: phi' = r cos phi tan theta, theta' = -r sin phi). With the filter at the shaft,
    the inertial lag (vehicle.rotor_lag_inertial 1) moves the filtered angles exactly so (the rotor stays aligned,
    phi_R = theta_R = 0); the printed Eqs. 15-16 (0) hold them, so the turn tilts the rotor against the body."""
    r, tau = 1.7, 0.17
    euler_rates = (r * np.cos(phi) * np.tan(theta), -r * np.sin(phi))
    psi_dot = r * np.cos(phi) / np.cos(theta)  # Eq. 2 with p = q = 0
    got = dyn.rotor_lag_rates(phi, theta, 0.0, 0.0, psi_dot, tau, 1.0)
    np.testing.assert_allclose(got, euler_rates, rtol=1e-12, atol=1e-15)
    assert dyn.rotor_lag_rates(phi, theta, 0.0, 0.0, psi_dot, tau, 0.0) == (0.0, 0.0)
    half = dyn.rotor_lag_rates(phi, theta, 0.0, 0.0, psi_dot, tau, 0.5)
    np.testing.assert_allclose(half, 0.5 * np.array(euler_rates), rtol=1e-12)
    # the model's right-hand side feeds it Eq. 2's yaw rate: at altitude, the filter at the shaft, the body
    # turning about it, the filtered angles move as the body's Euler angles do (and stay put as printed)
    for w, same in (("1", True), ("0", False)):
        m = _model(f"vehicle.rotor_lag_inertial={w}")
        x, a = m.initial_state(InitialCondition(altitude=50.0, roll=phi, pitch=theta, r=r, rotor_speed=300.0))
        nv = len(m.verts)
        dx, da, out = np.zeros_like(x), np.zeros(dyn.N_AUX), np.zeros(dyn.N_OUT)
        bufs = (np.zeros(nv), np.zeros(nv), np.zeros((nv, 3)))
        dyn.derivatives(
            x, a, 300.0, a[dyn.A_PSI], np.zeros(6), m.prm, m.verts, np.zeros(nv, np.bool_), dx, da, out, *bufs
        )
        np.testing.assert_allclose(dx[3:5], euler_rates, rtol=1e-12)
        if same:
            np.testing.assert_allclose(dx[12:14], dx[3:5], rtol=1e-12)
        else:
            assert tuple(dx[12:14]) == (0.0, 0.0)
    # without a yaw rate both forms are Eqs. 15-16: the filtered angles relax toward the body's at 1/tau
    lag = (0.02, -0.01)
    for w in (0.0, 1.0):
        got = dyn.rotor_lag_rates(phi + lag[0], theta + lag[1], lag[0], lag[1], 0.0, tau, w)
        np.testing.assert_allclose(got, (-lag[0] / tau, -lag[1] / tau), rtol=1e-12)


def test_the_inertial_rotor_lag_changes_nothing_without_a_turn():
    """A flight with the mass in the shaft's plane of symmetry (it pitches, hardly rolls or yaws: psi' =
    (q sin phi + r cos phi) / cos theta ~ 0) flies the same either way, to a micrometre; one started rolled and
    yawing does not."""
    from rotochute_sim.cli.simulate import simulate_trial

    cmd = Commands(np.array([0.0, 0.3, 1.3]), np.array([0.0, 3000.0, 0.0]) * np.pi / 30, np.full(3, np.pi))
    runs = {}
    for w in ("0", "1"):
        for turn in (0.0, 3.0):
            m = _model(f"vehicle.rotor_lag_inertial={w}")
            init = InitialCondition(altitude=10.0, roll=0.1 * turn, r=turn)  # in the air throughout
            tr = simulate_trial(m, cmd, init=init, duration=1.0, noise_m=0, radio=False)
            runs[w, turn] = np.column_stack([tr.truth["x_m"], tr.truth["y_m"], tr.truth["z_m"]])
    assert np.ptp(runs["0", 0.0][:, 0]) > 0.05  # it travels (pitched by the mass) ...
    np.testing.assert_allclose(runs["1", 0.0], runs["0", 0.0], rtol=0, atol=1e-6)  # ... the same way
    assert np.abs(runs["1", 3.0] - runs["0", 3.0]).max() > 1e-3
    with pytest.raises(ParamError, match="rotor_lag_inertial.*0 to 1"):
        _model("vehicle.rotor_lag_inertial=2")
