"""The project's library of physical effects the paper's model leaves out (contract: docs/EFFECTS.md).

Every effect adds a force (N) and a moment about the mass center (N m) in body axes B
(x forward, y right, z DOWN; the baseline thrust acts along ``s.thrust_dir_B`` ~ -K_B).
Defaults are zero (the effect is off until a value is given or fitted); ``typical`` holds a
realistic magnitude for this 91 g vehicle, used by tests and as the scale of a fit.
None keeps state between calls. ``diagnose`` fits every one of them to the residual loads;
``fit --effect NAME`` fits one by output error.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from rotochute_sim.effects.contract import Effect


def _cross(a, b) -> np.ndarray:
    """a x b for two 3-vectors (np.cross costs ~20 us a call; effects run at every model evaluation)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _hub_velocity(s) -> np.ndarray:
    """Velocity of the rotor hub relative to still air, body axes, m/s."""
    return s.vel_B + _cross(s.omega_B, s.r_cg_to_rotor_B)


def _thrust_load(s, force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A force applied at the rotor hub and its moment about the mass center."""
    return force, _cross(s.r_cg_to_rotor_B, force)


class ClimbInflow(Effect):
    """Climb inflow: at a fixed rotor speed the thrust falls as the rotor climbs along its axis.

    dT = -k V_c T, with V_c = (v_B + omega_B x r_CG->R) . n_T the axial climb rate of the hub
    (positive climbing along the thrust direction n_T); the change acts along n_T at the hub.
    Blade-element momentum theory at fixed collective: the climb velocity adds to the
    inflow and lowers the blade angle of attack, so dT/T ~ -V_c / (v_h + ...) (Leishman,
    Principles of Helicopter Aerodynamics, 2nd ed., 2006, secs. 2.6 and 3.3).
    """

    name = "climb_inflow"
    rotor_driven = True  # nothing with the rotor stopped
    params = {"k": 0.0}
    units: ClassVar[dict[str, str]] = {"k": "s/m"}
    typical: ClassVar[dict[str, float]] = {"k": 0.15}
    equation = "dT = -k * V_c * T along n_T at the hub, V_c = (v_B + w x r_R) . n_T  [k in s/m]"
    reference = "Leishman, Principles of Helicopter Aerodynamics, 2nd ed. (2006), secs. 2.6, 3.3 (BEMT in axial climb)"

    def loads(self, s):
        """Extra force (N) and moment about the mass center (N m), body axes B."""
        n = s.thrust_dir_B
        vc = float(_hub_velocity(s) @ n)
        return _thrust_load(s, -self.p["k"] * vc * s.thrust * n)


class RotorDrag(Effect):
    """Rotor in-plane drag (H-force): the spinning rotor resists in-plane airspeed in proportion to its speed.

    F_H = -c_h * Omega * v_perp at the hub, v_perp the hub airspeed in the rotor plane
    (v_hub minus its component along n_T). Profile drag of the advancing and retreating
    blades (H-force, Leishman 2006 sec. 3.4) and blade flapping give a drag linear in
    Omega R mu = v_perp (Mahony, Kumar & Corke, IEEE RAM 19(3), 2012; Martin & Salaun, ICRA 2010).
    """

    name = "rotor_drag"
    rotor_driven = True  # nothing with the rotor stopped
    params = {"c_h": 0.0}
    units: ClassVar[dict[str, str]] = {"c_h": "N*s^2/m"}
    typical: ClassVar[dict[str, float]] = {"c_h": 2.0e-4}
    equation = "F_H = -c_h * Omega * (v_hub - (v_hub . n_T) n_T) at the hub  [c_h in N s^2/m]"
    reference = (
        "Leishman (2006) sec. 3.4 (H-force); Mahony, Kumar & Corke, IEEE Robot. Autom. Mag. 19(3) 2012; "
        "Martin & Salaun, ICRA 2010"
    )

    def loads(self, s):
        """Extra force (N) and moment about the mass center (N m), body axes B."""
        n = s.thrust_dir_B
        v = _hub_velocity(s)
        v_perp = v - (v @ n) * n
        return _thrust_load(s, -self.p["c_h"] * abs(s.rotor_speed) * v_perp)


class ThrustMisalignment(Effect):
    """Thrust-axis misalignment: the rotor shaft is tilted by small angles from the body axis (fabrication).

    n_T' = n_T + delta x n_T with delta = (tilt_x, tilt_y, 0) rad (body axes, small angles):
    dF = T (delta x n_T) at the hub and its moment about the mass center. The paper
    (sec. VI) blames part of its attitude error on fabrication imperfections.
    """

    name = "thrust_misalignment"
    rotor_driven = True  # nothing with the rotor stopped
    params = {"tilt_x": 0.0, "tilt_y": 0.0}
    units: ClassVar[dict[str, str]] = {"tilt_x": "rad", "tilt_y": "rad"}
    typical: ClassVar[dict[str, float]] = {"tilt_x": 0.02, "tilt_y": -0.015}
    equation = "dF = T * (delta x n_T) at the hub, delta = (tilt_x, tilt_y, 0) rad"
    reference = "Hopping rotochute paper, sec. VI (fabrication imperfections); Leishman (2006) ch. 1 (thrust vector)"

    def loads(self, s):
        """Extra force (N) and moment about the mass center (N m), body axes B."""
        delta = np.array([self.p["tilt_x"], self.p["tilt_y"], 0.0])
        return _thrust_load(s, s.thrust * _cross(delta, s.thrust_dir_B))


class YawTorque(Effect):
    """Net yaw torque of the coaxial pair: the two rotors' drag torques do not cancel exactly.

    N = -c_q * Omega^2 * n_T (about the rotor axis; positive c_q turns the body positively
    about K_B). Rotor torque Q = C_Q rho A (Omega R)^2 R per rotor; a few percent imbalance
    between the upper and lower rotor leaves c_q Omega^2 (Coleman, NASA TP-3675, 1997;
    Leishman 2006 sec. 2.11 on coaxial rotors).
    """

    name = "yaw_torque"
    rotor_driven = True  # nothing with the rotor stopped
    params = {"c_q": 0.0}
    units: ClassVar[dict[str, str]] = {"c_q": "N*m*s^2"}
    typical: ClassVar[dict[str, float]] = {"c_q": 2.0e-9}
    equation = "M = -c_q * Omega^2 * n_T  [c_q in N m s^2]"
    reference = "Coleman, NASA TP-3675 (1997) coaxial rotor survey; Leishman (2006) sec. 2.11"

    def loads(self, s):
        """Extra force (N) and moment about the mass center (N m), body axes B."""
        return np.zeros(3), -self.p["c_q"] * s.rotor_speed**2 * s.thrust_dir_B


class HardeningCushion(Effect):
    """Hardening cushion: the foam stiffens as it is crushed (nonlinear stiffness), per contact vertex.

    F_i = -k3 * d_i^3 along the inertial vertical (out of the ground) at each vertex in
    contact with penetration d_i (m), added to the Goyal springs of Eqs. 20-40. Cellular
    foams stiffen toward densification (Gibson & Ashby, Cellular Solids, 2nd ed., 1997,
    ch. 5); cubic hardening as in Hunt & Crossley, J. Appl. Mech. 42 (1975). The paper
    (sec. VI) names "unaccounted for nonlinear spring and damper constants". Typical
    k3 = 1.2e6 N/m^3: at 1 cm, ~60 % of the 1.7 cm pad (foam near densification), a vertex
    carries 1.2 N more than its linear 0.77 N, a 2.5x stiffening.
    """

    name = "hardening_cushion"
    params = {"k3": 0.0}
    units: ClassVar[dict[str, str]] = {"k3": "N/m^3"}
    typical: ClassVar[dict[str, float]] = {"k3": 1.2e6}
    equation = "F_i = -k3 * d_i^3 * e_z(inertial, z down) at each vertex in contact  [k3 in N/m^3]"
    reference = "Gibson & Ashby, Cellular Solids (1997) ch. 5; Hunt & Crossley, J. Appl. Mech. 42 (1975)"

    def loads(self, s):
        """Extra force (N) and moment about the mass center (N m), body axes B."""
        r = np.asarray(s.contact_r_B, dtype=float).reshape(-1, 3)
        if r.size == 0:
            return np.zeros(3), np.zeros(3)
        zb = s.T_IB[2, :]  # inertial z axis in body axes
        d = s.pos_I[2] + r @ zb  # penetration from the geometry (z down)
        inside = d > 0.0
        if not np.any(inside):
            return np.zeros(3), np.zeros(3)
        c = -self.p["k3"] * d[inside] ** 3  # N along zb at each vertex
        # sum_i r_i x (c_i zb) = (sum_i c_i r_i) x zb
        return c.sum() * zb, _cross(c @ r[inside], zb)


class RoomDraft(Effect):
    """Steady room air current: the body drag of Eq. 9 acts on the airspeed, not the ground speed.

    F = -1/2 rho S C_D (|v_rel| v_rel - |v| v) at the CP, v_rel = v_B - T_IB^T (w_x, w_y, 0)
    (wind in the paper inertial frame, m/s); its moment about the mass center through
    r_CG->CP (as docs/EFFECTS.md's example; paper Eqs. 9-12; Hoerner, Fluid-Dynamic Drag, 1965).
    """

    name = "room_draft"
    params = {"wind_x": 0.0, "wind_y": 0.0}
    units: ClassVar[dict[str, str]] = {"wind_x": "m/s", "wind_y": "m/s"}
    typical: ClassVar[dict[str, float]] = {"wind_x": 0.8, "wind_y": -0.5}
    equation = "F = -0.5 rho S C_D (|v_rel| v_rel - |v| v) at the CP, v_rel = v_B - T_IB^T (wind_x, wind_y, 0)"
    reference = "Hopping rotochute paper Eqs. 9-12 with airspeed; Hoerner, Fluid-Dynamic Drag (1965); docs/EFFECTS.md"

    def loads(self, s):
        """Extra force (N) and moment about the mass center (N m), body axes B."""
        wind_I = np.array([self.p["wind_x"], self.p["wind_y"], 0.0])
        v = s.vel_B + _cross(s.omega_B, s.r_cg_to_cp_B)
        rel = v - s.T_IB.T @ wind_I
        q = 0.5 * s.air_density * s.body_cd * s.ref_area
        force = -q * (np.linalg.norm(rel) * rel - np.linalg.norm(v) * v)
        return force, _cross(s.r_cg_to_cp_B, force)


class BatterySag(Effect):
    """Battery voltage sag: the pack's internal resistance lowers the motor voltage under load, and the motor speed with it.

    V = V_batt - R_int I: the motor + ESC drive the rotor toward the commanded speed times
    V / V_batt = 1 - R_int I / V_batt (a speed-controlled motor at its supply limit; the speed
    of a DC motor follows its voltage), I the current the model draws at the rotor speed
    reached. Thrust, current and the rotor's torques then follow the model's own laws at the
    lower speed, so the rotor speed measured from the rotor markers shows it (Tremblay &
    Dessaint, World Electric Vehicle J. 3 (2009), internal-resistance battery model; motor
    speed ~ voltage, Hughes & Drury, Electric Motors and Drives, 4th ed., 2013, ch. 3).
    No load of its own: ``loads`` is zero, ``motor_target_factor`` carries it.
    """

    name = "battery_sag"
    rotor_driven = True  # nothing with the rotor stopped
    params = {"r_int": 0.0}
    units: ClassVar[dict[str, str]] = {"r_int": "ohm"}
    #: a small 2-cell LiPo, ~40 mOhm per cell: 0.46 V (8 %) lost at the 5.7 A of a 3200 rpm hop
    typical: ClassVar[dict[str, float]] = {"r_int": 0.08}
    equation = "motor target = Omega_cmd * (1 - r_int * I(Omega) / V_batt)  [r_int in ohm]"
    reference = (
        "Tremblay & Dessaint, World Electric Vehicle Journal 3 (2009); Hughes & Drury, Electric Motors and Drives "
        "(2013) ch. 3"
    )

    def loads(self, s):
        """Extra force (N) and moment about the mass center (N m), body axes B: none (it acts on the motor)."""
        return np.zeros(3), np.zeros(3)

    def motor_target_factor(self, s):
        """Share of the commanded speed the motor reaches at the current drawn now: 1 - R_int I / V_batt, >= 0."""
        return max(1.0 - self.p["r_int"] * s.current / s.battery_voltage, 0.0)


LIBRARY: list[type[Effect]] = [
    ClimbInflow,
    RotorDrag,
    ThrustMisalignment,
    YawTorque,
    HardeningCushion,
    RoomDraft,
    BatterySag,
]
