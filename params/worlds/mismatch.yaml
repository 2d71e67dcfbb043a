# The "mismatch" world: an independent build of the hopping rotochute, used as the truth
# behind tests of discovery (issue 10, item 5). Written apart from the model: it shares
# only the measured Table-1 mass properties and geometry (params/vehicle.yaml, read as
# they are) and differs from the model in FORM, not only in numbers. Every number of the
# world is here, with why it differs from the model's (params/*.yaml). Read by
# rotochute_sim/worlds/mismatch.py through the project's loader (model.params.load_section).

# --- mass properties: Table 1 plus a build scatter -------------------------------------
cg_offset_F: {value: [-0.6, 0.8, 0.0], unit: mm, source: "a rebuilt vehicle: the bare body's mass centre sits 1.0 mm from Table 1's (SL -0.6, BL +0.8 mm); the model assumes Table 1 exactly. The BL part tilts the resting vehicle sideways, which the model lacks"}

# --- rotor thrust: a power of rotor speed ------------------------------------------------
thrust_ref: {value: 1.46, unit: N, source: "calibrated (bench/world_calibration.py): thrust out of ground effect at thrust_ref_speed so 1 s pulses climb to 1.03, 1.97, 2.80, 3.51 m at 2800, 3200, 3600, 4000 rpm (paper H1-H4: 1.07, 1.83, 2.55, 3.11 m); the model: 1.43 N at 2800 rpm from T = a Omega + b Omega^2"}
thrust_ref_speed: {value: 2800.0, unit: rpm, source: "reference speed of thrust_ref and current_ref (first hop of the paper's Fig. 20)"}
thrust_exponent: {value: 1.85, unit: "-", source: "T ~ Omega^n with n = 1.85: fixed-pitch toy rotor, thrust a little below quadratic as the inflow grows (the model's law is linear + quadratic)"}
# ground effect: T_IGE / T_OGE = 1 + ge_gain * exp(-h / (ge_length R)), h = hub height
ge_gain: {value: 0.3, unit: "-", source: "exponential ground effect (a different form from the model's Cheeseman-Bennett 1/(1 - k (R/4h)^2)); +3.4 % at rest (hub 12.7 cm up), +10 % at h = R/2"}
ge_length: {value: 0.55, unit: "-", source: "decay length of the ground effect in rotor radii"}
rotor_radius: {value: 10.6, unit: cm, source: "Section III.A: blade radius 10.6 cm (as the model)"}
tpp_tau: {value: 0.17, unit: s, source: "Table 1 (measured from video, sec. IV.B): lag of the tip-path plane behind the shaft, carried here as a lagged unit vector (the model lags two Euler angles, Eqs. 15-18); with the model's numbers the two give the same pitch in powered flight within 0.1 deg (bench/world_calibration.py)"}

# --- motor and ESC: a slew-rate limit, then a first-order lag --------------------------
motor_slew_up: {value: 9000.0, unit: rpm/s, source: "the ESC ramps its speed reference at most this fast (a soft-start ESC); the model has no slew limit"}
motor_slew_down: {value: 20000.0, unit: rpm/s, source: "ESC reference ramp when the command falls"}
esc_tau: {value: 10.0, unit: ms, source: "time constant of the ESC reference toward the command inside the slew limit (keeps the right-hand side smooth for RK4)"}
motor_tau_up: {value: 0.16, unit: s, source: "rotor speed lag behind the ESC reference while speeding up (the model: 0.29 s, no slew)"}
motor_tau_down: {value: 0.12, unit: s, source: "rotor speed lag when slowing / coasting (the model: 0.079 s)"}
current_ref: {value: 5.0, unit: A, source: "battery current at thrust_ref_speed (the model: 4.9 A at 2800 rpm, quadratic in speed)"}
current_exponent: {value: 1.7, unit: "-", source: "I ~ Omega^1.7 (brushed motor, load torque ~ Omega^1.85 and falling efficiency)"}
motor_voltage: {value: 5.6, unit: V, source: "effective voltage at the motor (the model: 5.47 V): the voltage the battery sag's r_int I is a fraction of"}
battery_capacity: {value: 250.0, unit: mAh, source: "Section V: 250 mAh pack"}

# --- internal-mass servo --------------------------------------------------------------
servo_rate: {value: 200.0, unit: deg/s, source: "a different micro servo (the model: 180 deg/s)"}
servo_tau: {value: 40.0, unit: ms, source: "servo position loop near the target (the model: 50 ms)"}

# --- body aerodynamics (Eqs. 9-12), coefficients blended with rotor speed -------------
cd_powered: {value: 1.1, unit: "-", source: "10 % above the model's 1.0 (Table 1): the paper's force balance from motion capture is approximate"}
cd_unpowered: {value: 0.54, unit: "-", source: "10 % below the model's 0.6 (Table 1)"}
cp_wl_powered: {value: 16.0, unit: cm, source: "Table 1"}
cp_wl_unpowered: {value: 19.0, unit: cm, source: "Table 1"}
aero_blend_speed: {value: 1500.0, unit: rpm, source: "C_D and CP move from the unpowered to the powered value as the rotor speed rises to this (the model switches on the command, in one step)"}
damping_coeffs: {value: [-0.3, -0.3, -0.3], unit: "-", source: "Table 1, C_lp, C_mq, C_nr"}
air_density: {value: 1.18, unit: kg/m^3, source: "another day in the flight facility (the model: 1.2)"}
gravity: {value: 9.81, unit: m/s^2, source: "standard"}

# --- cushion: a paraboloid pad, and a superellipse cage ---------------------------------
pad_vertices: {value: 199, unit: "-", source: "vertices of the cushion pad on a sunflower lattice (equal projected area each; the model: 223 on a sphere + torus rim)"}
pad_radius: {value: 6.2, unit: cm, source: "horizontal radius of the pad"}
pad_curvature_radius: {value: 15.0, unit: cm, source: "radius of curvature of the paraboloid at its lowest point (the model's cushion centre: a 23 cm sphere): rests 2.4 deg tilted with the 6 g mass at 6 cm (the model: 1.32 deg, paper H0), and tips earlier as the thrust unloads it"}
bottom_wl: {value: 25.4, unit: cm, source: "Section III.A: 25.4 cm tall; CONVENTIONS.md: bottom at WL 25.4 cm"}
cage_half_width: {value: 12.4, unit: cm, source: "Section III.A: 24.8 cm maximum cage diameter"}
cage_exponent: {value: 2.5, unit: "-", source: "cage profile |r/a|^p + |(WL - WL_c)/b|^p = 1, p = 2.5: a boxier cage than the model's ellipse"}
cage_rings: {value: 8, unit: "-", source: "rings of cage vertices from above the pad edge to the top"}
cage_vertices_per_ring: {value: 18, unit: "-", source: "vertices per cage ring"}
cage_ring_gap: {value: 1.2, unit: cm, source: "the lowest cage ring sits this far above the pad edge (the pad carries the landings)"}
cage_top_ring_wl: {value: 1.5, unit: cm, source: "WL of the highest cage ring; F itself (WL 0) is a vertex too"}

# --- contact: nonlinear (Hunt-Crossley family) normal law, regularized Coulomb friction --------------------
# F_n = F_ref (d/d_ref)^n (1 + 1.5 alpha dd/dt) + C (d/d_ref)^m v_s tanh(dd/dt / v_s) per vertex, d the penetration
contact_force_ref: {value: 0.40, unit: N, source: "force of one pad vertex (0.62 cm^2) pressed contact_depth_ref in (foam + carpet in series): 80 N/m secant at 5 mm, 1.3 mm penetration at rest; the model: two linear Goyal spring-damper pairs, 76.6 N/m in series per 0.41 cm^2 vertex"}
contact_depth_ref: {value: 5.0, unit: mm, source: "reference depth of contact_force_ref"}
contact_exponent: {value: 1.25, unit: "-", source: "foam stiffening with depth (Hunt & Crossley 1975 form); the model is linear"}
contact_alpha: {value: 0.38, unit: s/m, source: "calibrated (bench/world_calibration.py): Hunt-Crossley damping (restitution ~ 1 - alpha v), sets the 1.2 m drop's bounce: 13.6 cm (paper D1: 14 cm simulated, 13 cm measured)"}
contact_damping_ref: {value: 1.0, unit: N*s/m, source: "calibrated (bench/world_calibration.py): slow-motion foam damping of one pad vertex in contact, so the rocking on the cushion decays within ~1 s of a drop; it saturates at impact speeds and leaves the bounce to contact_alpha"}
contact_damping_exponent: {value: 0.0, unit: "-", source: "depth exponent m of the slow damping (0: the same for every vertex in contact; Hunt-Crossley alone, m = n, leaves the rocking on the cushion undamped for seconds)"}
contact_damping_speed: {value: 50.0, unit: mm/s, source: "penetration speed above which the slow damping saturates (C v_s tanh(v / v_s))"}
friction_mu: {value: 2.6, unit: "-", source: "foam on carpet, another sample (the model: Table 1's 3.0)"}
friction_slip: {value: 5.0, unit: mm/s, source: "regularization speed of the Coulomb friction F_t = -mu F_n v_t / sqrt(v_t^2 + v_s^2); raised during hard impacts to the explicit step's stability bound (worlds/kernel.py)"}

# --- integration ----------------------------------------------------------------------
dt: {value: 0.25, unit: ms, source: "fixed-step RK4: the stiffest contact (pad at a hard impact) and the friction regularization stay inside RK4's stability region; halving it moves a hop apex and a drop bounce < 0.5 mm (test_worlds.py)"}
max_speed: {value: 200.0, unit: m/s, source: "divergence guard"}

# --- hidden effects: their typical sizes, the same physical size as effects/library.py ---
climb_inflow_k: {value: 0.15, unit: s/m, source: "library typical: thrust lost in axial climb, T exp(-k V_c) (first order: dT = -k V_c T)"}
rotor_drag_c_h: {value: 2.0e-4, unit: N*s^2/m, source: "library typical: H-force -c_h Omega v_inplane at the hub"}
thrust_misalignment_tilt_x: {value: 0.02, unit: rad, source: "library typical: shaft tilted about I_B"}
thrust_misalignment_tilt_y: {value: -0.015, unit: rad, source: "library typical: shaft tilted about J_B"}
yaw_torque_c_q: {value: 2.0e-9, unit: N*m*s^2, source: "library typical: net yaw torque c_q Omega^2 of the coaxial pair about the shaft"}
hardening_cushion_k3: {value: 1.2e6, unit: N/m^3, source: "library typical: k3 d^3 per model vertex; scaled here by pad vertex area / hardening_ref_area (same pressure)"}
hardening_ref_area: {value: 0.4123, unit: cm^2, source: "area per model vertex: 6.9 mm hexagonal lattice, spacing^2 sqrt(3)/2 (the library's k3 is per such vertex)"}
room_draft_wind_x: {value: 0.8, unit: m/s, source: "library typical: steady wind along paper x"}
room_draft_wind_y: {value: -0.5, unit: m/s, source: "library typical: steady wind along paper y"}
battery_sag_r_int: {value: 0.08, unit: ohm, source: "library typical: internal resistance; rotor speed target x (1 - r_int I / motor_voltage)"}
