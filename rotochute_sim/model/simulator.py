"""Fixed-step simulation of the model: the state of one run, stepping, recording.

    sim = Simulator(build_model())           # at rest on the cushion, settled
    sim.step(rotor_cmd=266.0, psi_cmd=np.pi)  # one dt, commands in rad/s and rad
    traj = sim.run(commands, t_end=3.0)       # piecewise-constant commands, recorded

A run goes through the compiled integrator (dynamics.run_schedule: commands, steps and
recording in one compiled loop), the library's effects evaluated inside the compiled
right-hand side from their current values. A Python effect (a user's file, or one the
library does not compile) takes the Python path: each of the four RK4 stages asks it for
its loads at that stage's state (the library effects of the model still compiled).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from rotochute_sim.effects.contract import moves_motor
from rotochute_sim.errors import CommandError, ModelDiverged
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.params import DEG, RPM
from rotochute_sim.model.vehicle import InitialCondition, Model

STATUS_TEXT = {
    dyn.DIVERGED_NONFINITE: "a state became NaN or infinite",
    dyn.DIVERGED_RUNAWAY: "speed or body rate ran away beyond integrator.max_speed / max_rate",
}


@dataclass
class Commands:
    """Piecewise-constant commands: from time_s[i] on, rotor speed (rad/s) and internal-mass angle (rad)."""

    time_s: np.ndarray
    rotor: np.ndarray
    psi: np.ndarray

    @classmethod
    def constant(cls, rotor: float = 0.0, psi: float = np.pi) -> Commands:
        """One command from t = 0 on."""
        return cls(np.array([0.0]), np.array([float(rotor)]), np.array([float(psi)]))

    @classmethod
    def pulse(cls, rotor: float, width: float, psi: float = np.pi, start: float = 0.0) -> Commands:
        """Rotor on at ``rotor`` rad/s for ``width`` s from ``start``, then off."""
        return cls(np.array([0.0, start, start + width]), np.array([0.0, rotor, 0.0]), np.array([psi, psi, psi]))

    def at(self, t: float) -> tuple[float, float]:
        """Command in force at time t (s)."""
        i = max(int(np.searchsorted(self.time_s, t + 1e-12, side="right")) - 1, 0)
        return float(self.rotor[i]), float(self.psi[i])


@dataclass
class Trajectory:
    """A recorded run: time (s), rigid states (paper), actuator states, diagnostics (dynamics.OUT_NAMES)."""

    t: np.ndarray
    x: np.ndarray
    a: np.ndarray
    out: np.ndarray
    rotor_cmd: np.ndarray
    psi_cmd: np.ndarray
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def pos_I(self) -> np.ndarray:
        """Mass center, paper inertial frame (z down), m."""
        return self.x[:, 0:3]

    @property
    def altitude(self) -> np.ndarray:
        """Mass-center altitude, m."""
        return -self.x[:, 2]

    @property
    def euler(self) -> np.ndarray:
        """Roll, pitch, yaw, rad."""
        return self.x[:, 3:6]

    @property
    def vel_B(self) -> np.ndarray:
        """u, v, w, m/s."""
        return self.x[:, 6:9]

    @property
    def omega_B(self) -> np.ndarray:
        """p, q, r, rad/s."""
        return self.x[:, 9:12]

    @property
    def rotor_speed(self) -> np.ndarray:
        """Rotor speed, rad/s."""
        return self.a[:, dyn.A_OMEGA]

    def col(self, name: str) -> np.ndarray:
        """A diagnostic column by name (thrust N, power W, current A, n_contact, ...)."""
        return self.out[:, dyn.OUT[name]]

    def cg_F(self) -> np.ndarray:
        """Mass center from F in body axes (m), per sample."""
        return self.out[:, dyn.OUT_CG : dyn.OUT_CG + 3]


class Snapshot:
    """Read-only view of the model at one evaluation, for effects (spec docs/EFFECTS.md; paper frames, SI)."""

    __slots__ = (
        "t",
        "pos_I",
        "euler",
        "T_IB",
        "vel_B",
        "omega_B",
        "mass",
        "inertia_B",
        "rotor_speed",
        "rotor_speed_cmd",
        "rotor_accel",
        "powered",
        "thrust",
        "thrust_dir_B",
        "rotor_height",
        "r_cg_to_rotor_B",
        "r_cg_to_cp_B",
        "body_cd",
        "ref_area",
        "ref_diameter",
        "air_density",
        "gravity",
        "battery_charge_used",
        "psi_im",
        "rotor_radius",
        "ge_factor",
        "current",
        "battery_voltage",
        "_contact",
        "contact_stiffness",
    )

    def __init__(
        self,
        model: Model,
        t: float,
        x: np.ndarray,
        a: np.ndarray,
        da: np.ndarray,
        out: np.ndarray,
        rotor_cmd: float,
        vdepth: np.ndarray,
        vfn: np.ndarray,
        vvel: np.ndarray,
    ) -> None:
        prm = model.prm
        self.t = t
        self.pos_I = x[0:3].copy()
        self.euler = x[3:6].copy()
        self.T_IB = np.array(dyn.T_IB_elements(x[3], x[4], x[5])).reshape(3, 3)  # Eq. 3 (frames.T_IB, compiled)
        self.vel_B = x[6:9].copy()
        self.omega_B = x[9:12].copy()
        self.mass = float(out[dyn.OUT_MASS])
        i = out[dyn.OUT_I : dyn.OUT_I + 6]
        self.inertia_B = np.array([[i[0], i[1], i[2]], [i[1], i[3], i[4]], [i[2], i[4], i[5]]])
        self.rotor_speed = float(a[dyn.A_OMEGA])
        self.rotor_speed_cmd = float(rotor_cmd)
        self.rotor_accel = float(da[dyn.A_OMEGA])
        self.powered = bool(rotor_cmd > 0.0)
        self.thrust = float(out[dyn.O_THRUST])
        self.thrust_dir_B = out[dyn.O_TDIR : dyn.O_TDIR + 3].copy()
        self.rotor_height = float(out[dyn.O_HEIGHT])
        self.r_cg_to_rotor_B = out[dyn.O_RR : dyn.O_RR + 3].copy()
        self.r_cg_to_cp_B = out[dyn.O_RCP : dyn.O_RCP + 3].copy()
        self.body_cd = float(out[dyn.O_CD])
        self.ref_area = float(prm[dyn.SREF])
        self.ref_diameter = float(prm[dyn.DREF])
        self.air_density = float(prm[dyn.RHO])
        self.gravity = float(prm[dyn.G])
        self.battery_charge_used = float(a[dyn.A_CHARGE])
        self.psi_im = float(a[dyn.A_PSI])
        self.rotor_radius = float(prm[dyn.ROTOR_R])
        self.ge_factor = float(out[dyn.O_GE])
        self.current = float(out[dyn.O_CURRENT])
        self.battery_voltage = float(prm[dyn.V_BATT])
        self.contact_stiffness = float(prm[dyn.K1N] * prm[dyn.K2N] / (prm[dyn.K1N] + prm[dyn.K2N]))
        self._contact = (model, out, vdepth, vfn, vvel)

    def _contact_arrays(self):
        model, out, vdepth, vfn, vvel = self._contact
        mask = ((vfn > 0.0) | (vdepth > 0.0)) & (out[dyn.O_NC] > 0)  # no vertex touched at this evaluation: none
        cg = out[dyn.OUT_CG : dyn.OUT_CG + 3]
        return mask, model.verts[mask] - cg, vdepth[mask], vfn[mask], vvel[mask]

    @property
    def contact_r_B(self) -> np.ndarray:
        """Vertices in contact, from the mass center, body axes (n,3), m."""
        return self._contact_arrays()[1]

    @property
    def contact_depth(self) -> np.ndarray:
        """Penetration of each vertex in contact (n,), m, positive into the ground."""
        return self._contact_arrays()[2]

    @property
    def contact_normal_force(self) -> np.ndarray:
        """Baseline normal force of each vertex in contact (n,), N."""
        return self._contact_arrays()[3]

    @property
    def contact_vel_I(self) -> np.ndarray:
        """Velocity of each contact point, inertial (n,3), m/s."""
        return self._contact_arrays()[4]


class Simulator:
    """One run of a model: state, time, fixed step; ``step``, ``run``, ``settle``, ``snapshot``."""

    def __init__(
        self, model: Model, dt: float | None = None, init: InitialCondition | None = None, settle: bool = True
    ) -> None:
        self.model = model
        self.dt = float(model.dt if dt is None else dt)
        if not (self.dt > 0 and np.isfinite(self.dt)):
            raise ValueError(f"time step must be positive, got {dt}")
        nv = model.n_vertices
        self.active = np.zeros(nv, dtype=np.bool_)
        self.idx = np.zeros(nv, dtype=np.int64)  # the active vertices, listed
        self.ws = np.zeros((9, model.n_states + dyn.N_AUX + 8))
        self.wq = np.zeros((6, 4))  # RK4 stages of the attitude quaternion
        self.out = np.zeros(dyn.N_OUT)
        self.vdepth = np.zeros(nv)
        self.vfn = np.zeros(nv)
        self.vvel = np.zeros((nv, 3))
        self.ext = np.zeros(6)
        self.t = 0.0
        self.rotor_cmd = 0.0
        self.psi_cmd = model.psi_im_ref
        self.effect_state = np.array([v for e in model.effects for v in e.states.values()], dtype=float)
        self.max_speed = float(model.params.get("integrator.max_speed"))
        self.max_rate = float(model.params.get("integrator.max_rate"))
        self.ctl = step_control(model.params, self.dt)
        self.wa = np.zeros((dyn.WA_ROWS, dyn.NY))  # the step control's stages
        self._cmd = (np.zeros(1, dtype=np.int64), np.zeros(1), np.zeros(1))  # advance()'s one command
        self.steplog = _EMPTY2  # give it rows (first step, steps) to log the big steps of the next run
        self.diverged: str | None = None
        if init is None:
            self.reset_on_ground(settle=settle)
        else:
            self.reset(init)

    # ---- state ------------------------------------------------------------------------------
    def reset(self, init: InitialCondition) -> None:
        """Start from an initial condition at t = 0."""
        self.x, self.a = self.model.initial_state(init)
        self.psi_cmd = float(self.a[dyn.A_PSI])
        self.rotor_cmd = 0.0
        self.t = 0.0
        self.diverged = None
        self.effect_state = np.array([v for e in self.model.effects for v in e.states.values()], dtype=float)

    def reset_on_ground(self, psi_im: float | None = None, settle: bool = True) -> None:
        """Upright with the cushion just touching, then (settle) rest on it for integrator.settle_time; t = 0 after."""
        psi = self.model.psi_im_ref if psi_im is None else psi_im
        self.reset(InitialCondition(altitude=self.model.resting_altitude(psi) + 1e-4, psi_im=psi))
        if settle:
            # The rest pose is part of the initial condition, so it is found at the model's own
            # step (integrator.dt) whatever this run's step: with stick friction the cushion's
            # balance is not unique (the tangential springs keep the path's preload) and the
            # path to it depended on the step, by 0.3 mrad of pitch between 0.5 and 0.25 ms,
            # which a 3200 rpm hop turned into 7.6 mm at touchdown (bench/convergence.py).
            run_dt, run_ctl = self.dt, self.ctl
            self.dt, self.ctl = self.model.dt, step_control(self.model.params, self.model.dt)
            try:
                self._settle(psi)
            finally:
                self.dt, self.ctl = run_dt, run_ctl
            self.t = 0.0
            self.a[dyn.A_CHARGE] = 0.0
            self.a[dyn.A_PHASE] = 0.0

    def _settle(self, psi: float) -> None:
        """Rest on the cushion for integrator.settle_time (internal mass at psi rad), at steps of self.dt."""
        # kinetic damping (dynamic relaxation): the rocking on the cushion is lightly
        # damped, so whenever the kinetic energy passes a peak the body's velocities are
        # zeroed; it then comes to rest at its static balance within a few swings
        t_settle = float(self.model.params.get("integrator.settle_time"))
        n_chunk = max(int(round(0.002 / self.dt)), 1)
        n_relax, n_final = int(0.8 * t_settle / (n_chunk * self.dt)), int(round(0.2 * t_settle / self.dt))
        inertia = self.model.mass_properties(psi).inertia
        mass = self.model.mass_properties(psi).mass
        eff, python = self.model.effect_block()
        if not python:  # compiled: the loop below in one call (dyn.settle_relax)
            m, cmd = self.model, self._cmd
            cmd[1][0], cmd[2][0] = self.rotor_cmd, self.psi_cmd
            done, status = dyn.settle_relax(
                self.x, self.a, m.prm, eff, m.verts, m.rmax, self.active, self.idx, self.ws, self.wq, self.out,
                self.vdepth, self.vfn, self.vvel, self.dt, cmd[0], cmd[1], cmd[2], self.max_speed, self.max_rate,
                self.ctl, self.wa, self.steplog, np.ascontiguousarray(inertia, dtype=float), float(mass),
                n_chunk, n_relax, n_final,
            )  # fmt: skip
            self.t += done * self.dt
            if status != dyn.OK:
                self._fail(status)
            return
        e_prev = 0.0
        for _ in range(n_relax):
            self.advance(n_chunk)
            w, v = self.x[9:12], self.x[6:9]
            e = 0.5 * w @ inertia @ w + 0.5 * mass * v @ v
            if e < e_prev:
                self.x[6:12] = 0.0
                e = 0.0
            e_prev = e
        self.advance(n_final)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the paper state x and the actuator state a."""
        return self.x.copy(), self.a.copy()

    def set_state(self, x: np.ndarray, a: np.ndarray, t: float = 0.0) -> None:
        """Replace the state (e.g. a settled state reused across runs)."""
        self.x, self.a, self.t = np.array(x, dtype=float), np.array(a, dtype=float), float(t)
        self.diverged = None

    def set_commands(self, rotor_cmd: float, psi_cmd: float) -> None:
        """Commands the model acts on from now: rotor speed (rad/s, >= 0) and internal-mass angle (rad)."""
        if not (np.isfinite(rotor_cmd) and np.isfinite(psi_cmd)):
            raise CommandError(f"commands must be finite numbers, got rotor {rotor_cmd} rad/s, psi_IM {psi_cmd} rad")
        travel = float(self.model.prm[dyn.SERVO_TRAVEL]) + 1e-9
        clamped = []
        if rotor_cmd < 0.0:
            clamped.append(f"rotor speed {rotor_cmd:.4g} rad/s ({rotor_cmd / RPM:.0f} rpm) to 0")
        if abs(psi_cmd) > travel:
            clamped.append(
                f"psi_IM {psi_cmd:.4g} rad ({psi_cmd / DEG:.0f} deg) to the servo's travel, "
                f"+-{travel:.4g} rad ({travel / DEG:.0f} deg)"
            )
        if clamped:
            warnings.warn("command clamped: " + "; ".join(clamped), stacklevel=2)
        self.rotor_cmd = max(float(rotor_cmd), 0.0)
        self.psi_cmd = float(np.clip(psi_cmd, -travel, travel))

    # ---- stepping ---------------------------------------------------------------------------
    def _fail(self, status: int) -> None:
        self.diverged = f"at t = {self.t:.4f} s: {STATUS_TEXT.get(status, 'unknown failure')}"
        raise ModelDiverged(self.diverged)

    def step(self, rotor_cmd: float | None = None, psi_cmd: float | None = None) -> None:
        """Advance one dt (commands optional: they persist)."""
        if rotor_cmd is not None or psi_cmd is not None:
            self.set_commands(
                self.rotor_cmd if rotor_cmd is None else rotor_cmd, self.psi_cmd if psi_cmd is None else psi_cmd
            )
        self.advance(1)

    def advance(self, n: int) -> None:
        """Advance n steps at the current commands."""
        if self.diverged:
            raise ModelDiverged(f"the run already diverged {self.diverged}")
        if n <= 0:
            return
        eff, python = self.model.effect_block()
        if python:
            for _ in range(n):
                self._step_effects(eff, python)
            return
        cmd = self._cmd
        cmd[1][0], cmd[2][0] = self.rotor_cmd, self.psi_cmd
        done, status, _, _ = self._schedule(eff, n, 0, cmd, 0, _EMPTY2, _EMPTY2, _EMPTY2, _EMPTY2, 0)
        self.t += done * self.dt
        if status != dyn.OK:
            self._fail(status)

    def _schedule(self, eff, n, step0, cmd, rec_every, rec_x, rec_a, rec_out, rec_cmd, rec_start):
        m = self.model
        return dyn.run_schedule(
            self.x,
            self.a,
            m.prm,
            eff,
            m.verts,
            m.rmax,
            self.active,
            self.idx,
            self.ws,
            self.wq,
            self.out,
            self.vdepth,
            self.vfn,
            self.vvel,
            n,
            self.dt,
            step0,
            cmd[0],
            cmd[1],
            cmd[2],
            rec_every,
            rec_x,
            rec_a,
            rec_out,
            rec_cmd,
            rec_start,
            self.max_speed,
            self.max_rate,
            self.ctl,
            self.wa,
            self.steplog,
        )

    # ---- Python effects: loads asked at every model evaluation --------------------------------
    def _eval(
        self,
        t: float,
        x: np.ndarray,
        a: np.ndarray,
        e: np.ndarray,
        dx: np.ndarray,
        da: np.ndarray,
        eff: np.ndarray,
        python: list,
        n_active: int,
    ) -> np.ndarray:
        m = self.model
        self.ext[:] = 0.0
        dyn.rhs(
            x,
            a,
            self.rotor_cmd,
            self.psi_cmd,
            self.ext,
            m.prm,
            eff,
            m.verts,
            self.idx,
            n_active,
            dx,
            da,
            self.out,
            self.vdepth,
            self.vfn,
            self.vvel,
        )
        s = Snapshot(m, t, x, a, da, self.out, self.rotor_cmd, self.vdepth, self.vfn, self.vvel)
        factor = 1.0
        for eff_py in python:  # an effect on the motor: the target it drives toward (docs/EFFECTS.md)
            if moves_motor(eff_py):
                factor *= float(eff_py.motor_target_factor(s))
        if factor != 1.0:
            if not (math.isfinite(factor) and factor >= 0.0):
                from rotochute_sim.effects import EffectError

                raise EffectError(f"an effect gave the motor target factor {factor} at t = {t:.4f} s: {python}")
            target = dyn.motor_target(m.prm, eff, self.rotor_cmd, float(self.out[dyn.O_CURRENT])) * factor
            da[dyn.A_OMEGA] = dyn.motor_rate(m.prm, target, float(a[dyn.A_OMEGA]))
            s.rotor_accel = float(da[dyn.A_OMEGA])
        force = np.zeros(3)
        moment = np.zeros(3)
        de = np.zeros(len(e))
        k = 0
        asked = {id(p) for p in python}
        for eff_py in m.effects:
            ns = len(eff_py.states)
            if id(eff_py) in asked:
                f, mo = eff_py.loads(s)
                force += np.asarray(f, dtype=float)
                moment += np.asarray(mo, dtype=float)
                if ns:
                    de[k : k + ns] = eff_py.derivatives(s, e[k : k + ns])
            k += ns
        if not all(math.isfinite(v) for v in (*force, *moment)):
            from rotochute_sim.effects import EffectError

            raise EffectError(f"an effect returned non-finite loads at t = {t:.4f} s: {python}")
        dyn.add_extra_loads(dx, self.out, force, moment)
        return de

    def _step_effects(self, eff: np.ndarray, python: list) -> None:
        """One RK4 step through the compiled stage helpers, every Python effect asked at every stage."""
        m, dt, h = self.model, self.dt, 0.5 * self.dt
        x, a, e = self.x, self.a, self.effect_state
        nx, na = len(x), len(a)
        n_active = dyn.mark_idx(x, a, dt, m.prm, m.verts, m.rmax, self.active, self.idx, self.out)
        dyn.clear_inactive(self.active, self.vdepth, self.vfn)  # no stale depth or force for the snapshots
        ks, kas, kqs = np.zeros((4, nx)), np.zeros((4, na)), np.zeros((4, 4))
        xt, at, qt = np.zeros(nx), np.zeros(na), np.zeros(4)
        q0 = np.array(dyn.quat_from_euler(x[3], x[4], x[5]))
        ke = [None] * 4
        ke[0] = self._eval(self.t, x, a, e, ks[0], kas[0], eff, python, n_active)
        dyn.stage_attitude_rate(x, q0, kqs[0])
        for s, hs in ((1, h), (2, h), (3, dt)):
            dyn.stage_state(xt, at, qt, x, a, q0, hs, ks[s - 1], kas[s - 1], kqs[s - 1], n_active, self.idx)
            ke[s] = self._eval(self.t + hs, xt, at, e + hs * ke[s - 1], ks[s], kas[s], eff, python, n_active)
            dyn.stage_attitude_rate(xt, qt, kqs[s])
        dyn.finish_step(x, a, q0, dt, ks, kas, kqs, n_active, self.idx, m.prm, m.verts, self.out)
        if len(e):
            e += dt / 6.0 * (ke[0] + 2 * ke[1] + 2 * ke[2] + ke[3])
        self.t += dt
        status = dyn.check_state(x, a, self.max_speed, self.max_rate)
        if status != dyn.OK:
            self._fail(status)

    def diagnostics(self) -> np.ndarray:
        """Diagnostics (dynamics.OUT_NAMES) at the current state and commands, effects included."""
        m = self.model
        eff, python = m.effect_block()
        dx, da = np.zeros(len(self.x)), np.zeros(len(self.a))
        saved_active, saved_idx = self.active, self.idx
        self.active, self.idx = np.zeros(m.n_vertices, dtype=np.bool_), np.zeros(m.n_vertices, dtype=np.int64)
        try:
            n_active = dyn.mark_idx(self.x, self.a, self.dt, m.prm, m.verts, m.rmax, self.active, self.idx, self.out)
            dyn.clear_inactive(self.active, self.vdepth, self.vfn)
            self._eval(self.t, self.x, self.a, self.effect_state, dx, da, eff, python, n_active)
        finally:
            self.active, self.idx = saved_active, saved_idx
        return self.out.copy()

    def snapshot(self) -> Snapshot:
        """The effects' view of the current state (paper frames, SI)."""
        m = self.model
        dx, da = np.zeros(len(self.x)), np.zeros(len(self.a))
        active = np.zeros(m.n_vertices, dtype=np.bool_)
        dyn.mark_active(self.x, self.a, self.dt, m.prm, m.verts, m.rmax, active, self.out)
        dyn.derivatives_effects(
            self.x,
            self.a,
            self.rotor_cmd,
            self.psi_cmd,
            np.zeros(6),
            m.prm,
            m.effect_block()[0],
            m.verts,
            active,
            dx,
            da,
            self.out,
            self.vdepth,
            self.vfn,
            self.vvel,
        )
        return Snapshot(
            m,
            self.t,
            self.x,
            self.a,
            da,
            self.out.copy(),
            self.rotor_cmd,
            self.vdepth.copy(),
            self.vfn.copy(),
            self.vvel.copy(),
        )

    # ---- runs -------------------------------------------------------------------------------
    def run(self, commands: Commands | None, t_end: float, record_dt: float | None = None) -> Trajectory:
        """Run to t_end (s) under piecewise-constant commands, recording every record_dt (default: every step)."""
        rec_every = max(int(round((record_dt or self.dt) / self.dt)), 1)
        n_total = int(round((t_end - self.t) / self.dt))
        n_rec = n_total // rec_every + 1
        rec_x = np.zeros((n_rec, dyn.N_RIGID))
        rec_a = np.zeros((n_rec, len(self.a)))
        rec_out = np.zeros((n_rec, dyn.N_OUT))
        rec_t = np.zeros(n_rec)
        rec_cmd = np.zeros((n_rec, 2))
        commands = commands or Commands.constant(self.rotor_cmd, self.psi_cmd)
        if np.any(np.diff(commands.time_s) < 0):
            raise CommandError("command times must not decrease")
        eff, python = self.model.effect_block()
        if not python:  # the compiled loop loaded (numba's cache) before the clock starts: start-up, not stepping
            self._schedule(eff, 0, 0, _ONE_CMD, 0, _EMPTY2, _EMPTY2, _EMPTY2, _EMPTY2, 0)
        # record the start
        self.set_commands(*commands.at(self.t))
        rec_x[0], rec_a[0], rec_out[0], rec_t[0] = self.x[: dyn.N_RIGID], self.a, self.diagnostics(), self.t
        rec_cmd[0] = self.rotor_cmd, self.psi_cmd
        k = 1
        wall, cpu = time.perf_counter(), time.process_time()
        step0 = int(round(self.t / self.dt))
        # a command takes effect at the step nearest its time (commands between steps are not delayed)
        cmd_steps = np.rint(np.asarray(commands.time_s) / self.dt).astype(np.int64)
        rotor = np.maximum(np.asarray(commands.rotor, dtype=float), 0.0)
        if python or self.diverged:
            k = self._run_python(
                commands, cmd_steps, step0, n_total, rec_every, n_rec, rec_x, rec_a, rec_out, rec_t, rec_cmd
            )
        else:
            for i in range(len(cmd_steps)):  # the warnings and checks of set_commands, once per command
                self.set_commands(float(commands.rotor[i]), float(commands.psi[i]))
            travel = float(self.model.prm[dyn.SERVO_TRAVEL]) + 1e-9
            psi = np.clip(np.asarray(commands.psi, dtype=float), -travel, travel)
            t0 = self.t
            done, status, k, _ = self._schedule(
                eff, n_total, step0, (cmd_steps, rotor, psi), rec_every, rec_x, rec_a, rec_out, rec_cmd, 1
            )
            rec_t[1:k] = t0 + np.arange(1, k) * rec_every * self.dt
            self.t = t0 + done * self.dt
            last = step0 + max(done - 1, 0)  # the commands of the last step taken stay in force
            i_cmd = max(int(np.searchsorted(cmd_steps, last, side="right")) - 1, 0)
            self.rotor_cmd, self.psi_cmd = float(rotor[i_cmd]), float(psi[i_cmd])
            if status != dyn.OK:
                try:
                    self._fail(status)
                except ModelDiverged:
                    pass
        traj = Trajectory(rec_t[:k], rec_x[:k], rec_a[:k], rec_out[:k], rec_cmd[:k, 0], rec_cmd[:k, 1])
        traj.meta["wall_s"] = time.perf_counter() - wall  # stepping and recording, s
        traj.meta["cpu_s"] = time.process_time() - cpu  # the same in processor time (one core), s
        traj.meta["model_s"] = float(self.t - rec_t[0])  # model time run, s
        if self.diverged:
            traj.meta["diverged"] = self.diverged
        return traj

    def _run_python(self, commands, cmd_steps, step0, n_total, rec_every, n_rec, rec_x, rec_a, rec_out, rec_t, rec_cmd):
        """run() on the Python path (a Python effect): segments between command changes and records; returns rows."""
        k = 1
        change_steps = sorted(set(cmd_steps.tolist()))
        s = 0
        try:
            while s < n_total:
                i_cmd = max(int(np.searchsorted(cmd_steps, step0 + s, side="right")) - 1, 0)
                self.set_commands(float(commands.rotor[i_cmd]), float(commands.psi[i_cmd]))
                next_change = next((c - step0 for c in change_steps if c - step0 > s), n_total)
                next_rec = (s // rec_every + 1) * rec_every
                n = min(next_change, next_rec, n_total) - s
                self.advance(n)
                s += n
                if s % rec_every == 0 and k < n_rec:
                    rec_x[k], rec_a[k], rec_t[k] = self.x[: dyn.N_RIGID], self.a, self.t
                    rec_out[k] = self.diagnostics()
                    rec_cmd[k] = self.rotor_cmd, self.psi_cmd
                    k += 1
        except ModelDiverged:
            pass
        return k


_EMPTY2 = np.zeros((0, 0))


def step_control(P, dt: float) -> np.ndarray:
    """The step-control settings of dynamics.run_schedule from params/integrator.yaml (SI) for steps of dt (s)."""
    ctl = np.zeros(dyn.N_CTL)
    if float(P.get("integrator.adaptive")) != 0.0:
        ctl[dyn.CTL_MAX_STEPS] = max(int(float(P.get("integrator.adaptive_max_step")) / dt + 1e-9), 1)
    ctl[dyn.CTL_RTOL] = float(P.get("integrator.adaptive_rtol"))
    atol = ctl[dyn.CTL_ATOL :]
    length, angle = float(P.get("integrator.adaptive_atol_length")), float(P.get("integrator.adaptive_atol_angle"))
    speed, rate = float(P.get("integrator.adaptive_atol_speed")), float(P.get("integrator.adaptive_atol_rate"))
    atol[0:3] = length  # 3-5 stay 0: the Euler angles follow the quaternion
    atol[6:9] = speed
    atol[9:12] = rate
    atol[12:14] = angle
    atol[dyn.Y_A + dyn.A_OMEGA] = rate
    atol[dyn.Y_A + dyn.A_PHASE] = angle
    atol[dyn.Y_A + dyn.A_CHARGE] = float(P.get("integrator.adaptive_atol_charge"))
    atol[dyn.Y_A + dyn.A_PSI] = angle
    atol[dyn.Y_Q : dyn.Y_Q + 4] = angle
    return ctl


_ONE_CMD = (np.zeros(1, dtype=np.int64), np.zeros(1), np.zeros(1))


def simulate(
    model: Model,
    commands: Commands | None,
    t_end: float,
    init: InitialCondition | None = None,
    record_dt: float = 0.002,
    dt: float | None = None,
) -> Trajectory:
    """Run a model from an initial condition (default: settled on the ground) to t_end (s)."""
    sim = Simulator(model, dt=dt, init=init)
    return sim.run(commands, t_end, record_dt=record_dt)
