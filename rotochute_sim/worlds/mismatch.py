"""The mismatch world: an independent hopping rotochute to test the model and discovery against (issue 10, item 5).

    world = MismatchWorld(effects={"climb_inflow": {"k": 0.15}})
    world.reset_on_ground(psi_im=np.pi)          # at rest on its own cushion
    world.set_commands(293.0, np.pi); world.advance(2000)   # as rotochute_sim.model.simulator.Simulator
    trial = simulate_trial([(0, 0, 180), (0.3, 2800, 180), (1.3, 0, 180)], duration=5.0)

The physics (worlds/kernel.py, worlds/shape.py) is written apart from the model's: it
shares only the measured Table-1 mass properties and geometry (params/vehicle.yaml) and
differs in form (thrust law, ground effect, motor slew and lag, tip-path-plane lag,
cushion shape, contact law, drag blending, a 1 mm mass-centre offset); every number is in
params/worlds/mismatch.yaml with the reason it differs. It imports nothing of the model's
loads: only model.params (the loader and Table 1), sensing (markers, Vicon noise, the
Futaba link) and trials (the file format).

Hidden effects (``effects={name: {param: value}}`` or ``"name:k=v,..."``) are the library's
physics in the world's own terms, with the same names, parameters and physical sizes as
rotochute_sim.effects.library; an effect named without values is at its typical size.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from rotochute_sim.errors import ModelDiverged
from rotochute_sim.model.params import RPM, load_params, params_dir
from rotochute_sim.sensing.markers import MarkerLayout, add_vicon_noise, marker_positions_world_batch
from rotochute_sim.sensing.radio import FutabaLink, load_radio_params
from rotochute_sim.trials.format import InternalMass, Trial
from rotochute_sim.trials.truth import truth_columns
from rotochute_sim.worlds import kernel as K
from rotochute_sim.worlds.build import load_world_params, pack_params, world_params_path
from rotochute_sim.worlds.hidden import EFFECTS, WorldError, parse_effects, parse_world_spec
from rotochute_sim.worlds.shape import build_shape

__all__ = [
    "EFFECTS",
    "MismatchWorld",
    "WorldError",
    "WorldRun",
    "world_params_path",
    "load_world_params",
    "parse_effects",
    "parse_world_spec",
    "simulate_trial",
]

#: indices of the actuator vector ``a`` (as rotochute_sim.model.dynamics.A_*: the sim node reads them)
A_OMEGA, A_PHASE, A_CHARGE, A_PSI = 0, 1, 2, 3

_INIT_KEYS = ("altitude", "x", "y", "roll", "pitch", "yaw", "vx", "vy", "vz", "p", "q", "r", "rotor_speed", "psi_im")


def _init_value(init: Any, key: str) -> Any:
    if isinstance(init, Mapping):
        return init.get(key, None if key == "psi_im" else 0.0)
    return getattr(init, key, None if key == "psi_im" else 0.0)


def euler_from_R(R: np.ndarray) -> np.ndarray:
    """Paper Euler angles (phi, theta, psi), rad, of body->inertial matrices (..., 3, 3) by Eqs. 46-48."""
    theta = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    phi = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    psi = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([phi, theta, psi], axis=-1)


def R_from_quat(q: np.ndarray) -> np.ndarray:
    """Body->inertial matrices (..., 3, 3) of quaternions (..., 4) in (w, x, y, z) order (scipy: scalar last)."""
    q = np.asarray(q, dtype=float)
    return Rotation.from_quat(np.roll(q.reshape(-1, 4), -1, axis=-1)).as_matrix().reshape(q.shape[:-1] + (3, 3))


@dataclass
class WorldRun:
    """A recorded run of the world: times (s), kernel states (N, 21), diagnostics (N, kernel.N_OUT)."""

    t: np.ndarray
    s: np.ndarray
    out: np.ndarray

    @property
    def R(self) -> np.ndarray:
        """Body->inertial matrices (N, 3, 3)."""
        return R_from_quat(self.s[:, K.S_Q : K.S_Q + 4])

    @property
    def pos_I(self) -> np.ndarray:
        """Mass centre, paper inertial (z down), m."""
        return self.s[:, K.S_POS : K.S_POS + 3]

    @property
    def altitude(self) -> np.ndarray:
        """Mass-centre altitude, m."""
        return -self.s[:, K.S_POS + 2]

    @property
    def euler(self) -> np.ndarray:
        """Roll, pitch, yaw (rad), yaw unwrapped."""
        e = euler_from_R(self.R)
        e[:, 2] = np.unwrap(e[:, 2])
        return e

    @property
    def vel_B(self) -> np.ndarray:
        """u, v, w, m/s."""
        return np.einsum("nji,nj->ni", self.R, self.s[:, K.S_VEL : K.S_VEL + 3])

    @property
    def omega_B(self) -> np.ndarray:
        """p, q, r, rad/s."""
        return self.s[:, K.S_W : K.S_W + 3]

    @property
    def rotor_speed(self) -> np.ndarray:
        """Lower-rotor speed, rad/s."""
        return self.s[:, K.S_OMEGA]

    def col(self, name: str) -> np.ndarray:
        """A diagnostic by name (kernel.OUT_NAMES: thrust N, current A, n_contact, normal_force N, ...)."""
        return self.out[:, K.OUT_NAMES.index(name)]

    def states(self) -> dict[str, np.ndarray]:
        """The state dictionary trials.truth.truth_columns takes."""
        return {
            "pos_I": self.pos_I,
            "euler": self.euler,
            "vel_B": self.vel_B,
            "omega_B": self.omega_B,
            "rotor_speed": self.rotor_speed,
            "phase": self.s[:, K.S_PHASE],
            "psi_im": self.s[:, K.S_PSI],
            "n_contact": self.col("n_contact"),
        }


class MismatchWorld:
    """The independent vehicle, stepped like rotochute_sim.model.simulator.Simulator (duck-typed for the sim node).

    ``params_file``: a world of params/worlds other than the base one (e.g. world_params_path("second_build")),
    or a user's file of the same form; ``name`` is its file's stem.
    """

    def __init__(
        self,
        effects: Any = None,
        seed: int = 0,
        overrides: Mapping[str, float] | None = None,
        params_file: str | Path | None = None,
        dt: float | None = None,
    ) -> None:
        """The world with hidden ``effects`` ({name: {param: value}} or "name:k=v,..."); ``seed`` of its marker noise."""
        self.wp = load_world_params(params_file, overrides)
        self.params_file = Path(params_file) if params_file is not None else world_params_path()
        self.name = self.params_file.stem
        self.overrides = dict(overrides or {})
        self.effects = parse_effects(effects, self.wp)
        self.seed = int(seed)
        self.shape = build_shape(self.wp)
        self.verts = self.shape.vertices_F
        self.prm = pack_params(self.wp, self.shape, float(self.wp["dt"]))
        self.dt = float(self.wp["dt"] if dt is None else dt)
        self.eff = np.zeros(K.N_EFF)
        for name, vals in self.effects.items():
            for k, v in vals.items():
                self.eff[EFFECTS[name][k]] = v
        self.max_speed = float(self.wp["max_speed"])
        self.psi_im_ref = float(load_params().get("vehicle.internal_mass_psi_ref"))
        self.d_im = float(self.prm[K.D_IM])
        self.s = np.zeros(K.N_STATE)
        self.t = 0.0
        self.rotor_cmd = 0.0
        self.psi_cmd = self.psi_im_ref
        self.diverged: str | None = None
        self._rec = np.zeros((1, K.N_STATE))
        self._rec_out = np.zeros((1, K.N_OUT))
        self.reset_on_ground(settle=False)

    @property
    def dt(self) -> float:
        """Fixed RK4 step, s."""
        return self._dt

    @dt.setter
    def dt(self, value: float) -> None:
        value = float(value)
        if not (value > 0 and math.isfinite(value)):
            raise WorldError(f"time step must be positive, got {value}")
        self._dt = value
        self.prm[K.DT_STAB] = value  # the friction's stability bound follows the step

    @classmethod
    def from_spec(cls, spec: str, seed: int = 0) -> MismatchWorld:
        """The world of a --world string, WORLD[:effect[:k=v,...],...] (WORLD one of params/worlds)."""
        name, effects = parse_world_spec(spec)
        return cls(effects=effects, seed=seed, params_file=world_params_path(name))

    def __repr__(self) -> str:
        eff = ",".join(f"{n}:" + ",".join(f"{k}={v:g}" for k, v in p.items()) for n, p in self.effects.items())
        return f"MismatchWorld({self.name}, {eff or 'no hidden effect'})"

    @property
    def spec(self) -> str:
        """The world as a --world string: WORLD[:effect:k=v,...]."""
        eff = ",".join(f"{n}:" + ",".join(f"{k}={v:g}" for k, v in p.items()) for n, p in self.effects.items())
        return self.name + (f":{eff}" if eff else "")

    def stamp(self) -> str:
        """A hash of everything that decides the world's motion (its parameter files, overrides, effects, kernel source)."""
        h = hashlib.sha256()
        h.update(self.params_file.read_bytes())
        h.update(world_params_path().read_bytes())  # the base world, which another world's file amends
        h.update((params_dir() / "vehicle.yaml").read_bytes())
        for mod in ("kernel.py", "shape.py", "mismatch.py"):
            h.update((Path(__file__).parent / mod).read_bytes())
        h.update(repr((sorted(self.overrides.items()), sorted(self.effects.items()), self.dt)).encode())
        return h.hexdigest()[:16]

    # ---- mass properties ------------------------------------------------------------------
    def mass_properties(self, psi_im: float) -> tuple[float, np.ndarray, np.ndarray]:
        """(mass kg, mass centre from F m, [I] about it kg m^2) with the internal mass at psi_IM (rad)."""
        cg, inertia = np.zeros(3), np.zeros((3, 3))
        m = K.mass_properties(self.prm, float(psi_im), cg, inertia)
        return float(m), cg, inertia

    def cg_F_at(self, psi_im: float) -> np.ndarray:
        """The world's true mass centre from F (m, body axes) at psi_IM (rad), for marker positions."""
        return self.mass_properties(psi_im)[1]

    # ---- state ----------------------------------------------------------------------------
    def reset(self, init: Any) -> None:
        """Start at t = 0 from an initial condition (attributes or keys of model.vehicle.InitialCondition: m, rad, world m/s, rad/s)."""
        vals = {k: _init_value(init, k) for k in _INIT_KEYS}
        for k, v in vals.items():
            if v is not None and not math.isfinite(float(v)):
                raise WorldError(f"initial condition '{k}' is not finite ({v!r})")
        s = np.zeros(K.N_STATE)
        s[K.S_POS : K.S_POS + 3] = [vals["x"], vals["y"], -vals["altitude"]]
        s[K.S_VEL : K.S_VEL + 3] = [vals["vx"], -vals["vy"], -vals["vz"]]  # world (Z up) -> paper (z down)
        rot = Rotation.from_euler("ZYX", [vals["yaw"], vals["pitch"], vals["roll"]])  # Eq. 3: 3-2-1
        s[K.S_Q : K.S_Q + 4] = np.roll(rot.as_quat(), 1)
        s[K.S_W : K.S_W + 3] = [vals["p"], vals["q"], vals["r"]]
        s[K.S_N : K.S_N + 3] = rot.as_matrix() @ np.array(K.shaft_axis_B(self.eff))
        s[K.S_OMEGA] = s[K.S_OMREF] = vals["rotor_speed"]
        s[K.S_PSI] = self.psi_im_ref if vals["psi_im"] is None else float(vals["psi_im"])
        self.s = s
        self.t = 0.0
        self.rotor_cmd = 0.0
        self.psi_cmd = float(s[K.S_PSI])
        self.diverged = None

    def rest_pose(self, psi_im: float, yaw: float = 0.0) -> tuple[float, float, float]:
        """Static equilibrium on the cushion (mass-centre z m, roll rad, pitch rad): weight against the vertex forces, zero moment.

        Solved with scipy least squares on the contact law's elastic part, apart from the
        integrator (test_worlds checks a dynamic settle against it).
        """
        m, cg, _ = self.mass_properties(psi_im)
        r_b = self.verts - cg
        fref, dref, cexp = self.prm[K.F_REF], self.prm[K.D_REF], self.prm[K.C_EXP]
        k3 = self.eff[K.K3] * self.prm[K.AREA_RATIO]
        w = m * self.prm[K.G]

        def resid(x: np.ndarray) -> np.ndarray:
            z, phi, theta = x
            R = Rotation.from_euler("ZYX", [yaw, theta, phi]).as_matrix()
            r_i = r_b @ R.T
            d = np.maximum(z + r_i[:, 2], 0.0)
            f = fref * (d / dref) ** cexp + k3 * d**3  # up (-z) on the body
            mom = np.cross(r_i, np.column_stack([np.zeros_like(f), np.zeros_like(f), -f])).sum(axis=0)
            return np.array([(f.sum() - w) / w, mom[0] / (w * 0.05), mom[1] / (w * 0.05)])

        z0 = -(float(self.wp["bottom_wl"]) - cg[2]) + 1e-3
        sol = least_squares(resid, [z0, 0.0, 0.0], xtol=1e-14, ftol=1e-14, gtol=1e-14)
        return float(sol.x[0]), float(sol.x[1]), float(sol.x[2])

    def resting_altitude(self, psi_im: float | None = None) -> float:
        """Mass-centre altitude (m) with the cushion bottom just touching the ground, upright."""
        cg = self.cg_F_at(self.psi_im_ref if psi_im is None else psi_im)
        return float(self.wp["bottom_wl"] - cg[2])

    def reset_on_ground(self, psi_im: float | None = None, settle: bool = True) -> None:
        """At rest on the cushion (settle: at its static equilibrium; else upright, just touching); t = 0."""
        psi = self.psi_im_ref if psi_im is None else float(psi_im)
        if settle:
            z, phi, theta = self.rest_pose(psi)
            self.reset({"altitude": -z, "roll": phi, "pitch": theta, "psi_im": psi})
        else:
            self.reset({"altitude": self.resting_altitude(psi) + 1e-4, "psi_im": psi})

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the kernel state and of the actuator view ``a`` (as Simulator.state(): set_state takes them back)."""
        return self.s.copy(), self.a

    def set_state(self, s: np.ndarray, a: np.ndarray | None = None, t: float = 0.0) -> None:
        """Replace the kernel state (e.g. a settled state reused across runs); ``a`` is inside it and ignored."""
        self.s, self.t, self.diverged = np.array(s, dtype=float), float(t), None

    # ---- the Simulator-like view (paper frames, SI) --------------------------------------
    @property
    def R(self) -> np.ndarray:
        """Body->inertial matrix now."""
        return R_from_quat(self.s[K.S_Q : K.S_Q + 4])

    @property
    def x(self) -> np.ndarray:
        """Rigid state as the model's x[0:12]: position (paper, m), Euler angles (rad), u v w (m/s), p q r (rad/s)."""
        R = self.R
        return np.concatenate(
            [
                self.s[K.S_POS : K.S_POS + 3],
                euler_from_R(R),
                R.T @ self.s[K.S_VEL : K.S_VEL + 3],
                self.s[K.S_W : K.S_W + 3],
            ]
        )

    @property
    def a(self) -> np.ndarray:
        """Actuator state as the model's a: rotor speed (rad/s), rotor phase (rad), charge drawn (C), psi_IM (rad)."""
        return self.s[[K.S_OMEGA, K.S_PHASE, K.S_CHARGE, K.S_PSI]].copy()

    @property
    def pos_I(self) -> np.ndarray:
        """Mass centre, paper inertial (z down), m."""
        return self.s[K.S_POS : K.S_POS + 3].copy()

    @property
    def euler(self) -> np.ndarray:
        """Roll, pitch, yaw, rad."""
        return euler_from_R(self.R)

    @property
    def vel_B(self) -> np.ndarray:
        """u, v, w, m/s."""
        return self.R.T @ self.s[K.S_VEL : K.S_VEL + 3]

    @property
    def omega_B(self) -> np.ndarray:
        """p, q, r, rad/s."""
        return self.s[K.S_W : K.S_W + 3].copy()

    @property
    def rotor_speed(self) -> float:
        """Lower-rotor speed, rad/s."""
        return float(self.s[K.S_OMEGA])

    @property
    def rotor_phase(self) -> float:
        """Lower-rotor phase relative to the body, rad (g4/g5 turn with it)."""
        return float(self.s[K.S_PHASE])

    @property
    def psi_im(self) -> float:
        """Internal-mass angle now, rad."""
        return float(self.s[K.S_PSI])

    @property
    def cg_F(self) -> np.ndarray:
        """True mass centre from F now (m, body axes)."""
        return self.cg_F_at(self.psi_im)

    def diagnostics(self) -> dict[str, float]:
        """Loads and diagnostics at the current state and commands (kernel.OUT_NAMES)."""
        ds, out = np.zeros(K.N_STATE), np.zeros(K.N_OUT)
        K.evaluate(self.s, self.rotor_cmd, self.psi_cmd, self.prm, self.eff, self.verts, ds, out)
        return dict(zip(K.OUT_NAMES, out.tolist()))

    # ---- stepping -------------------------------------------------------------------------
    def set_commands(self, rotor_cmd: float, psi_cmd: float) -> None:
        """Commands the vehicle acts on from now: rotor speed (rad/s, >= 0) and internal-mass angle (rad)."""
        if not (math.isfinite(rotor_cmd) and math.isfinite(psi_cmd)):
            raise WorldError(f"commands must be finite, got rotor {rotor_cmd} rad/s, psi_IM {psi_cmd} rad")
        if rotor_cmd < 0 or abs(psi_cmd) > math.pi + 1e-9:
            raise WorldError(
                f"commands out of range: rotor {rotor_cmd:.4g} rad/s (>= 0), psi_IM {psi_cmd:.4g} rad (+-pi)"
            )
        self.rotor_cmd, self.psi_cmd = float(rotor_cmd), float(psi_cmd)

    def step(self, rotor_cmd: float | None = None, psi_cmd: float | None = None) -> None:
        """Advance one dt (commands optional: they persist)."""
        if rotor_cmd is not None or psi_cmd is not None:
            self.set_commands(
                self.rotor_cmd if rotor_cmd is None else rotor_cmd, self.psi_cmd if psi_cmd is None else psi_cmd
            )
        self.advance(1)

    def advance(
        self,
        n: int,
        rec_every: int = 0,
        rec: np.ndarray | None = None,
        rec_out: np.ndarray | None = None,
        rec_k: int = 0,
        step0: int = 0,
    ) -> int:
        """Advance n steps at the current commands; with rec_every, record into rec from row rec_k at global steps (step0 + i) on that grid; returns the next row."""
        if self.diverged:
            raise ModelDiverged(f"the world already diverged {self.diverged}")
        if n <= 0:
            return rec_k
        rec = self._rec if rec is None else rec
        rec_out = self._rec_out if rec_out is None else rec_out
        done, status, k = K.integrate(
            self.s,
            int(n),
            self.dt,
            self.rotor_cmd,
            self.psi_cmd,
            self.prm,
            self.eff,
            self.verts,
            int(rec_every),
            rec,
            rec_out,
            int(rec_k),
            int(step0),
            self.max_speed,
        )
        self.t += done * self.dt
        if status != K.OK:
            self.diverged = f"at t = {self.t:.4f} s: a state became non-finite or ran away ({self!r})"
            raise ModelDiverged(self.diverged)
        return k

    def run(self, times: np.ndarray, rotor: np.ndarray, psi: np.ndarray, t_end: float, record_dt: float) -> WorldRun:
        """Run from now to t_end (s) under piecewise-constant acted commands (times s, rad/s, rad), recorded every record_dt."""
        every = int(round(record_dt / self.dt))
        if every < 1 or abs(every * self.dt - record_dt) > 1e-9:
            raise WorldError(f"record_dt {record_dt:g} s must be a whole number of steps of {self.dt:g} s")
        n_total = int(round((t_end - self.t) / self.dt))
        n_rec = n_total // every + 1
        rec = np.zeros((n_rec, K.N_STATE))
        rec_out = np.zeros((n_rec, K.N_OUT))
        cmd_steps = np.rint((np.asarray(times, float) - self.t) / self.dt).astype(np.int64)
        i0 = max(int(np.searchsorted(cmd_steps, 0, side="right")) - 1, 0)
        self.set_commands(float(rotor[i0]), float(psi[i0]))
        rec[0] = self.s
        ds = np.zeros(K.N_STATE)
        K.evaluate(self.s, self.rotor_cmd, self.psi_cmd, self.prm, self.eff, self.verts, ds, rec_out[0])
        k, step = 1, 0
        changes = sorted({int(c) for c in cmd_steps if 0 < c < n_total})
        for stop in [*changes, n_total]:
            if stop > step:
                k = self.advance(stop - step, every, rec, rec_out, k, step)
                step = stop
            i = max(int(np.searchsorted(cmd_steps, step, side="right")) - 1, 0)
            self.set_commands(float(rotor[i]), float(psi[i]))
        t = np.arange(k) * every * self.dt
        return WorldRun(t, rec[:k], rec_out[:k])


def _acted_commands(
    t: np.ndarray, rot: np.ndarray, psi: np.ndarray, t_end: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times s, rotor rad/s, psi rad) as the vehicle gets them: the Futaba link's output for commands as sent (s, rad/s, rad)."""
    link = FutabaLink.from_commands(t, rot, psi, params=load_radio_params(), hold=True, servo_initial=float(psi[0]))
    p = link.params
    arrivals = np.arange(p.frame_phase + p.latency, t_end + p.frame_period, p.frame_period)
    r_out, s_out, _ = link.outputs(arrivals + 1e-9)
    times = np.r_[0.0, arrivals]
    r_out = np.r_[0.0, r_out]
    s_out = np.r_[link.output(0.0)[1], s_out]
    keep = np.r_[True, (np.diff(r_out) != 0) | (np.diff(s_out) != 0)]
    return times[keep], r_out[keep], s_out[keep]


def _commands_arrays(commands: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Commands as sent, (time s, rotor rad/s, psi rad): an object with time_s/rotor/psi (rad/s, rad) or rows (time s, rpm, deg)."""
    if all(hasattr(commands, k) for k in ("time_s", "rotor", "psi")):
        t, rot, psi = (np.asarray(getattr(commands, k), dtype=float) for k in ("time_s", "rotor", "psi"))
    else:
        rows = np.asarray(commands, dtype=float)
        if rows.ndim != 2 or rows.shape[1] != 3 or len(rows) == 0:
            raise WorldError(f"commands must be rows (time s, rotor rpm, servo deg), got shape {rows.shape}")
        t, rot, psi = rows[:, 0], rows[:, 1] * RPM, np.radians(rows[:, 2])
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(rot)) and np.all(np.isfinite(psi))):
        raise WorldError("commands must be finite numbers")
    if np.any(np.diff(t) < 0) or t[0] < 0:
        raise WorldError("command times must start at >= 0 s and not decrease")
    if t[0] > 0:  # before the first row: motor off, servo at its first value
        t, rot, psi = np.r_[0.0, t], np.r_[0.0, rot], np.r_[psi[0], psi]
    return t, rot, psi


def simulate_trial(
    commands: Any,
    init: Any = None,
    effects: Any = None,
    noise_mm: float = 0.5,
    occlusion: float = 0.02,
    seed: int | None = None,
    duration: float | None = None,
    rate_hz: float = 500.0,
    name: str = "mismatch-world",
    world: MismatchWorld | None = None,
    layout: MarkerLayout | None = None,
) -> Trial:
    """A trial of the mismatch world as the Vicon records it: markers (world frame, noise_mm per axis, occlusion rate), commands as sent, truth.

    ``commands``: rows (time s, rpm, deg) or an object with time_s, rotor (rad/s), psi (rad),
    as sent over the radio (the Futaba link acts on them); ``init``: a start (as
    model.vehicle.InitialCondition or a dict), default at rest on the cushion;
    ``duration`` default: last command + 2 s. ``world`` (else a new one with ``effects``).
    """
    world = world if world is not None else MismatchWorld(effects=effects, seed=seed or 0)
    seed = world.seed if seed is None else int(seed)
    if not (math.isfinite(noise_mm) and noise_mm >= 0):
        raise WorldError(f"noise_mm must be >= 0, got {noise_mm}")
    if not 0.0 <= occlusion <= 1.0:
        raise WorldError(f"occlusion must be in [0, 1], got {occlusion}")
    t_cmd, rot_cmd, psi_cmd = _commands_arrays(commands)
    t_end = float(t_cmd[-1] + 2.0) if duration is None else float(duration)
    frame_dt = 1.0 / float(rate_hz)
    if not (t_end > 0 and math.isfinite(t_end)):
        raise WorldError(f"duration must be a positive number of s, got {t_end}")
    if init is None:
        world.reset_on_ground(psi_im=float(psi_cmd[0]), settle=True)
        start = "settled on the ground"
    else:
        world.reset(init if _init_value(init, "psi_im") is not None else {**_init_dict(init), "psi_im": psi_cmd[0]})
        start = "initial condition"
    times, rot, psi = _acted_commands(t_cmd, rot_cmd, psi_cmd, t_end)
    n_frames = int(math.floor(t_end * rate_hz + 1e-9)) + 1
    try:
        run = world.run(times, rot, psi, (n_frames - 1) * frame_dt, frame_dt)
    except ModelDiverged as exc:
        raise WorldError(f"the world {world.spec} diverged {exc}") from None
    layout = layout or MarkerLayout.default()
    states = run.states()
    cg = run.out[:, K.O_CG : K.O_CG + 3]
    markers = marker_positions_world_batch(run.pos_I, run.R, cg, states["phase"], layout)
    markers = add_vicon_noise(markers, noise_mm * 1e-3, occlusion, rng=seed)
    return Trial(
        name=name,
        description=f"{world.name} world ({world.spec}), {start}",
        frame_rate_hz=float(rate_hz),
        layout=layout,
        internal_mass=InternalMass(world.d_im, float(states["psi_im"][0])),
        frame=np.arange(len(run.t), dtype=np.int64),
        time=run.t,
        markers=markers,
        marker_names=tuple(layout.names),
        cmd_time=t_cmd,
        rotor_cmd=rot_cmd,
        servo_cmd=psi_cmd,
        truth=truth_columns(run.t, states),
        extra={
            "simulated": {
                "world": world.spec,
                "world_stamp": world.stamp(),
                "start": start,
                "noise_mm": float(noise_mm),
                "occlusion": float(occlusion),
                "seed": int(seed),
                "dt_s": world.dt,
            }
        },
        source=f"{world.name} world",
        length_unit="mm",
    )


def _init_dict(init: Any) -> dict[str, Any]:
    return {k: _init_value(init, k) for k in _INIT_KEYS}
