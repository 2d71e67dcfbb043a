# The "third_build" world: a third build of the hopping rotochute, for judging discovery on a
# pattern of mismatch no rule of the search was tuned on (written 2026-12-24, after the search's
# rules were set on the mismatch and second_build worlds). Same kernel and forms as the
# mismatch world (worlds/kernel.py), other components: only the numbers in which it differs
# from params/worlds/mismatch.yaml are here, each with why. Loaded by
# rotochute_sim/worlds/build.py (load_world_params).

# --- mass properties: the mass centre up the shaft --------------------------------------
cg_offset_F: {value: [0.4, 0.7, -0.6], unit: mm, source: "a third rebuild: the battery strapped higher (SL +0.4, BL +0.7, WL -0.6 mm); the mismatch world -0.6, +0.8, 0"}

# --- rotor: a steeper thrust curve, a weaker and longer ground effect --------------------
thrust_ref: {value: 1.50, unit: N, source: "calibrated (python bench/world_calibration.py third_build): 1 s pulses climb to 0.97, 1.83, 2.56, 3.02 m at 2800, 3200, 3600, 4000 rpm (paper H1-H4: 1.07, 1.83, 2.55, 3.11 m); the 1.2 m drop bounces 15.5 cm (paper D1 14)"}
thrust_exponent: {value: 2.05, unit: "-", source: "T ~ Omega^2.05: stiffer blades that keep their pitch (the mismatch world 1.85, second_build 1.6)"}
ge_gain: {value: 0.2, unit: "-", source: "a weaker ground effect (the mismatch world 0.3)"}
ge_length: {value: 0.7, unit: "-", source: "decays over 0.7 rotor radii (the mismatch world 0.55)"}

# --- motor and ESC: a slower ESC ramp, a quicker motor that coasts longer -----------------
motor_slew_up: {value: 6000.0, unit: rpm/s, source: "a gentler soft-start ramp (the mismatch world 9000)"}
motor_slew_down: {value: 15000.0, unit: rpm/s, source: "ESC reference ramp when the command falls (the mismatch world 20000)"}
esc_tau: {value: 15.0, unit: ms, source: "ESC reference lag inside the slew limit (the mismatch world 10 ms)"}
motor_tau_up: {value: 0.12, unit: s, source: "a lighter rotor pair (the mismatch world 0.16, the model 0.29 without slew)"}
motor_tau_down: {value: 0.15, unit: s, source: "coasting down longer (the mismatch world 0.12, the model 0.079)"}
current_exponent: {value: 1.8, unit: "-", source: "I ~ Omega^1.8 (the mismatch world 1.7)"}
motor_voltage: {value: 5.8, unit: V, source: "a fresh pack (the model 5.47 V)"}

# --- internal-mass servo ----------------------------------------------------------------
servo_rate: {value: 240.0, unit: deg/s, source: "a quicker micro servo (the model: 180 deg/s)"}
servo_tau: {value: 30.0, unit: ms, source: "servo position loop near the target (the model: 50 ms)"}

# --- body aerodynamics ------------------------------------------------------------------
cd_powered: {value: 1.06, unit: "-", source: "6 % above the model's 1.0"}
cd_unpowered: {value: 0.56, unit: "-", source: "7 % below the model's 0.6"}
cp_wl_powered: {value: 17.0, unit: cm, source: "1 cm below Table 1's 16 cm"}
cp_wl_unpowered: {value: 18.5, unit: cm, source: "0.5 cm above Table 1's 19 cm"}
aero_blend_speed: {value: 1200.0, unit: rpm, source: "C_D and CP reach the powered values at this rotor speed (the mismatch world 1500)"}
air_density: {value: 1.16, unit: kg/m^3, source: "a warm day (the model: 1.2)"}

# --- cushion: a rounder pad with more vertices, a boxier cage ----------------------------
pad_vertices: {value: 241, unit: "-", source: "vertices of the pad's sunflower lattice (the mismatch world 199, the model 223)"}
pad_radius: {value: 6.6, unit: cm, source: "a larger pad (the mismatch world 6.2 cm)"}
pad_curvature_radius: {value: 12.0, unit: cm, source: "a rounder paraboloid (the mismatch world 15 cm, the model's sphere 23 cm): rests more tilted and tips earlier"}
cage_exponent: {value: 3.0, unit: "-", source: "a boxier cage profile (the mismatch world 2.5)"}

# --- contact: a softer foam that stiffens more, bouncier, less friction ---------------------
contact_force_ref: {value: 0.34, unit: N, source: "force of one pad vertex pressed 5 mm in: 68 N/m (the mismatch world 0.40 N)"}
contact_exponent: {value: 1.4, unit: "-", source: "a foam that stiffens more with depth (the mismatch world 1.25)"}
contact_alpha: {value: 0.33, unit: s/m, source: "a livelier foam: the 1.2 m drop bounces higher (the mismatch world 0.38)"}
friction_mu: {value: 2.2, unit: "-", source: "foam on a smoother carpet (the model: Table 1's 3.0)"}
