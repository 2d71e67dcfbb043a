"""The vehicle model: parameters packed for the compiled dynamics, state layout, initial states.

``Model`` holds what does not change during a run (parameters, hull, effects);
``rotochute_sim.model.simulator.Simulator`` holds a run's state and steps it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from rotochute_sim.effects import Effect, EffectError, library_effects, load_effect
from rotochute_sim.errors import ParamError
from rotochute_sim.model import dynamics as dyn
from rotochute_sim.model.hull import Hull, build_hull
from rotochute_sim.model.massprops import MassProps, bare_body, compose
from rotochute_sim.model.params import DEG, RPM, Params, load_params


def pack_params(P: Params) -> np.ndarray:
    """The flat SI parameter vector the compiled dynamics read (index names in dynamics.PRM_NAMES)."""
    v, c, r, e = P["vehicle"], P["contact"], P["rotor"], P["environment"]
    bare = bare_body(P)
    ib = bare.inertia
    values = {
        "g": e["gravity"],
        "rho": e["air_density"],
        "m_b": bare.mass,
        "cgb_x": bare.cg_F[0],
        "cgb_y": bare.cg_F[1],
        "cgb_z": bare.cg_F[2],
        "Ib_xx": ib[0, 0],
        "Ib_xy": ib[0, 1],
        "Ib_xz": ib[0, 2],
        "Ib_yy": ib[1, 1],
        "Ib_yz": ib[1, 2],
        "Ib_zz": ib[2, 2],
        "m_im": bare.im_mass,
        "P_x": bare.P_F[0],
        "P_y": bare.P_F[1],
        "P_z": bare.P_F[2],
        "d_im": v["internal_mass_d_ref"],
        "R_x": v["rotor_hub_F"][0],
        "R_y": v["rotor_hub_F"][1],
        "R_z": v["rotor_hub_F"][2],
        "cp_x": v["cp_lateral_F"][0],
        "cp_y": v["cp_lateral_F"][1],
        "cp_wl_pow": v["cp_wl_powered"],
        "cp_wl_unpow": v["cp_wl_unpowered"],
        "cd_pow": v["cd_powered"],
        "cd_unpow": v["cd_unpowered"],
        "clp": v["damping_coeffs"][0],
        "cmq": v["damping_coeffs"][1],
        "cnr": v["damping_coeffs"][2],
        "D": v["ref_diameter"],
        "S": v["ref_area"],
        "tau": v["rotor_lag_tau"],
        "lag_inertial": v["rotor_lag_inertial"],
        "k1n": c["k1n"],
        "k1t": c["k1t"],
        "k2n": c["k2n"],
        "k2t": c["k2t"],
        "c1n": c["c1n"],
        "c1t": c["c1t"],
        "c2n": c["c2n"],
        "c2t": c["c2t"],
        "mu": c["mu"],
        "T_lin": r["thrust_lin"],
        "T_quad": r["thrust_quad"],
        "rotor_R": v["rotor_radius"],
        "ge_strength": r["ge_strength"],
        "ge_min_ratio": r["ge_min_height_ratio"],
        "tau_up": r["motor_tau_up"],
        "tau_down": r["motor_tau_down"],
        "inv_accel": r["motor_inv_accel"],
        "I_0": r["current_0"],
        "I_lin": r["current_lin"],
        "I_quad": r["current_quad"],
        "V_batt": r["battery_voltage"],
        "servo_rate": r["servo_rate"],
        "servo_tau": r["servo_tau"],
        "servo_travel": r["servo_travel"],
        "rmax": 1.0,  # set by Model from the hull (reach of any vertex from the mass center, m)
    }
    prm = np.zeros(dyn.N_PRM)
    for name, i in dyn.PRM.items():
        prm[i] = float(values[name])
    return prm


def pack_effects(effects: Sequence[Effect]) -> tuple[np.ndarray, list[Effect]]:
    """The effect block the compiled dynamics read (dynamics.EFF_NAMES: a flag and the values of each library effect), and the effects left to Python.

    A library effect (its own class, not a subclass) is evaluated compiled, from the values
    in its ``p`` at the time of the call; any other effect, and a second copy of one, stays a
    Python effect asked at every model evaluation.
    """
    if not effects:
        return dyn.NO_EFFECTS, []
    eff = np.zeros(dyn.N_EFF)
    python: list[Effect] = []
    lib = library_effects()
    for e in effects:
        names = dyn.EFFECT_PARAMS.get(e.name)
        if names is None or type(e) is not lib.get(e.name) or e.states or eff[dyn.EFF[e.name]] != 0.0:
            python.append(e)
            continue
        eff[dyn.EFF[e.name]] = 1.0
        for n in names:
            v = float(e.p[n])
            if not np.isfinite(v):
                raise EffectError(f"effect '{e.name}': parameter '{n}' must be a finite number, got {v}")
            eff[dyn.EFF[f"{e.name}.{n}"]] = v
    return eff, python


@dataclass(frozen=True)
class InitialCondition:
    """A start in the paper's quantities: mass-center altitude (m), Euler angles (rad), world-frame velocity (m/s), body rates (rad/s)."""

    altitude: float = 0.0
    x: float = 0.0
    y: float = 0.0  # paper cross range
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    vx: float = 0.0  # world frame (Z up), as the CLI takes it
    vy: float = 0.0
    vz: float = 0.0
    p: float = 0.0
    q: float = 0.0
    r: float = 0.0
    rotor_speed: float = 0.0
    psi_im: float | None = None

    KEYS = ("altitude", "x", "y", "roll", "pitch", "yaw", "vx", "vy", "vz", "p", "q", "r", "rotor_speed", "psi_im")

    @classmethod
    def parse(cls, text: str) -> InitialCondition:
        """From ``altitude=1.2,roll=4,pitch=-3,vx=0,p=0`` (m, deg, m/s world, deg/s body, rpm; keys left out are zero)."""
        vals: dict[str, float] = {}
        for item in filter(None, (t.strip() for t in text.split(","))):
            key, eq, val = item.partition("=")
            key = key.strip()
            if not eq or key not in cls.KEYS:
                raise ParamError(f"--init '{item}': expected KEY=VALUE with KEY one of {', '.join(cls.KEYS)}")
            try:
                num = float(val)
            except ValueError:
                raise ParamError(f"--init '{item}': '{val}' is not a number") from None
            if not np.isfinite(num):
                raise ParamError(f"--init '{item}': not finite")
            if key == "altitude" and num < 0:
                raise ParamError(f"--init '{item}': the mass centre's height above the ground (m) must be >= 0")
            scale = {
                "roll": DEG,
                "pitch": DEG,
                "yaw": DEG,
                "p": DEG,
                "q": DEG,
                "r": DEG,
                "psi_im": DEG,
                "rotor_speed": RPM,
            }.get(key, 1.0)
            vals[key] = num * scale
        return cls(**vals)


class Model:
    """The hopping rotochute: parameters, hull, mass properties and the extra effects."""

    def __init__(self, params: Params | None = None, effects: Iterable[Effect | str] = ()) -> None:
        self.params = params if params is not None else load_params()
        self.hull: Hull = build_hull(self.params)
        self.prm = pack_params(self.params)
        self.verts = np.ascontiguousarray(self.hull.vertices_F, dtype=float)
        self.bare = bare_body(self.params)
        reach = np.linalg.norm(self.verts - self.bare.cg_F, axis=1).max()
        self.rmax = float(reach + self.params.get("vehicle.internal_mass_d_ref"))  # bound over psi_IM
        self.prm[dyn.RMAX] = self.rmax
        effs = [load_effect(e) for e in effects]
        for spec, vals in self.params.effects.items():  # effects a params overlay names (library or file.py:Class)
            named = load_effect(spec, vals)
            same = [e for e in effs if e.name == named.name]
            if not same:
                effs.append(named)
            for e in same:  # given as well (--effect): the overlay's values
                e.p.update(vals)
        self.effects: list[Effect] = effs
        self.dt = float(self.params.get("integrator.dt"))

    @property
    def n_vertices(self) -> int:
        """Hull vertices (cushion + cage)."""
        return len(self.verts)

    @property
    def n_states(self) -> int:
        """Size of the paper's ODE state: 12 rigid body + 2 rotor lag + 12 per vertex."""
        return dyn.N_RIGID + dyn.N_SPRING * self.n_vertices

    def mass_properties(self, psi_im: float) -> MassProps:
        """Mass properties with the internal mass at psi_IM (rad)."""
        return compose(self.bare, float(self.prm[dyn.D_IM]), psi_im)

    def cg_F(self, psi_im: float, d_im: float | None = None) -> np.ndarray:
        """Mass center from F in body axes (m) with the internal mass at psi_IM (rad), d_im (m, default the model's); cached."""
        d = float(self.prm[dyn.D_IM]) if d_im is None else float(d_im)
        key = (float(psi_im), d)
        cache = self.__dict__.setdefault("_cg_cache", {})
        if key not in cache:
            if len(cache) > 4096:
                cache.clear()
            cache[key] = np.asarray(compose(self.bare, d, float(psi_im)).cg_F, dtype=float).copy()
        return cache[key]

    @property
    def psi_im_ref(self) -> float:
        """Internal-mass angle of Table 1 (rad)."""
        return float(self.params.get("vehicle.internal_mass_psi_ref"))

    def resting_altitude(self, psi_im: float | None = None) -> float:
        """Mass-center altitude (m) with the cushion bottom just touching the ground, upright."""
        mp = self.mass_properties(self.psi_im_ref if psi_im is None else psi_im)
        return float(self.params.get("hull.cushion_bottom_wl") - mp.cg_F[2])

    def initial_state(self, ic: InitialCondition) -> tuple[np.ndarray, np.ndarray]:
        """Paper state x (n_states) and actuator state a from an initial condition."""
        from rotochute_sim.model.frames import T_IB, world_to_paper

        x = np.zeros(self.n_states)
        euler = np.array([ic.roll, ic.pitch, ic.yaw])
        x[0:3] = [ic.x, ic.y, -ic.altitude]
        x[3:6] = euler
        v_I = world_to_paper(np.array([ic.vx, ic.vy, ic.vz]))
        x[6:9] = T_IB(euler).T @ v_I
        x[9:12] = [ic.p, ic.q, ic.r]
        x[12:14] = euler[:2]
        a = np.zeros(dyn.N_AUX)
        a[dyn.A_OMEGA] = ic.rotor_speed
        a[dyn.A_PSI] = self.psi_im_ref if ic.psi_im is None else ic.psi_im
        self._load_springs(x, float(a[dyn.A_PSI]))
        return x, a

    def _load_springs(self, x: np.ndarray, psi_im: float) -> None:
        """Vertices that start below the ground get their normal springs at the static split of that depth.

        The two normal springs are in series, so a vertex pressed d into the ground carries
        k1 k2/(k1+k2) d with s1n = k2 d/(k1+k2) and s2n = -k1 d/(k1+k2) (Eqs. 20, 24); a start
        at a measured pose on the ground then begins loaded, not sinking in anew.
        """
        from rotochute_sim.model.frames import T_IB

        cg = self.mass_properties(psi_im).cg_F
        depth = x[2] + (T_IB(x[3:6]) @ (self.verts - cg).T)[2]
        k1, k2 = self.prm[dyn.K1N], self.prm[dyn.K2N]
        springs = x[dyn.N_RIGID :].reshape(-1, dyn.N_SPRING)
        touching = depth > 0
        springs[touching, 2] = k2 / (k1 + k2) * depth[touching]
        springs[touching, 5] = -k1 / (k1 + k2) * depth[touching]

    def with_params(self, params: Params) -> Model:
        """The same model (effects included) with other parameters."""
        return Model(params, [type(e)(**e.p) for e in self.effects])

    def effect_block(self) -> tuple[np.ndarray, list[Effect]]:
        """pack_effects of the model's effects as they are now (fitted values included)."""
        return pack_effects(self.effects)

    def n_effect_states(self) -> int:
        """States declared by the effects."""
        return sum(len(e.states) for e in self.effects)


def build_model(
    overlays: Sequence[str | Mapping] = (), sets: Sequence[str] = (), effects: Sequence[str | Effect] = ()
) -> Model:
    """A model from the shipped parameters plus overlays, KEY=VALUE sets and effects."""
    return Model(load_params(overlays, sets), effects)


def effect_class(model: Model, name: str, given: Sequence[Effect] = ()) -> type[Effect] | None:
    """The class of the effect called ``name``: one of ``given`` (effects about to be added), else the model's own,
    else the library's; None if none is."""
    return next((type(e) for e in (*given, *model.effects) if e.name == name), None) or library_effects().get(name)


def effect_key(model: Model, key: str, given: Sequence[Effect] = ()) -> tuple[str, str] | None:
    """(effect, parameter) of ``key`` when it names an effect's parameter ("hardening_cushion.k3": one of ``given``,
    the model's or the library's, effect_class); None for a model parameter (section.key[i]); a parameter the effect
    lacks is a ParamError naming those it has."""
    head, dot, tail = key.rpartition(".")
    if not dot or head in model.params.entries or "[" in tail:
        return None
    cls = effect_class(model, head, given)
    if cls is None:
        return None
    if tail not in cls.params:
        raise ParamError(f"effect '{head}' has no parameter '{tail}' (has: {', '.join(cls.params) or 'none'})")
    return head, tail
