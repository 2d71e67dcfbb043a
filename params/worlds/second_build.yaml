# The "second_build" world: another build of the hopping rotochute, for testing discovery on a
# mismatch of another pattern than the "mismatch" world's (so that a rule of the search tuned to
# one world's differences shows up on the other). Same kernel and forms as the mismatch world
# (worlds/kernel.py: a power-law thrust, an exponential ground effect, a slew-limited ESC, a
# paraboloid pad with a Hunt-Crossley contact, blended drag), but other components: only the
# numbers in which it differs from params/worlds/mismatch.yaml are here (the rest are that
# file's), each with why. Loaded by rotochute_sim/worlds/build.py (load_world_params).

# --- mass properties: the mass centre off the other way, and down the shaft --------------
cg_offset_F: {value: [0.9, -0.5, 0.5], unit: mm, source: "another rebuild: the bare body's mass centre 1.1 mm from Table 1's (SL +0.9, BL -0.5, WL +0.5 mm: the battery strapped lower); the mismatch world: -0.6, +0.8, 0"}

# --- rotor: a flatter thrust curve, a stronger and shorter ground effect ------------------
thrust_ref: {value: 1.53, unit: N, source: "calibrated (python bench/world_calibration.py second_build): 1 s pulses climb to 0.99, 1.88, 2.83, 3.57 m at 2800, 3200, 3600, 4000 rpm (paper H1-H4: 1.07, 1.83, 2.55, 3.11 m)"}
thrust_exponent: {value: 1.6, unit: "-", source: "T ~ Omega^1.6: softer blades that flatten (lose pitch) as they speed up; the mismatch world 1.85, the model linear + quadratic"}
ge_gain: {value: 0.45, unit: "-", source: "a stronger ground effect near the pad (+1.3 % at rest, hub 12.7 cm up; +15 % at h = R/2)"}
ge_length: {value: 0.4, unit: "-", source: "decays over 0.4 rotor radii (the mismatch world 0.55)"}

# --- motor and ESC: a quicker ESC ramp, a slower motor ---------------------------------
motor_slew_up: {value: 12000.0, unit: rpm/s, source: "a quicker soft-start ramp (the mismatch world 9000)"}
motor_slew_down: {value: 30000.0, unit: rpm/s, source: "ESC reference ramp when the command falls (the mismatch world 20000)"}
motor_tau_up: {value: 0.22, unit: s, source: "a heavier rotor pair: slower to speed up (the mismatch world 0.16, the model 0.29 without slew)"}
motor_tau_down: {value: 0.09, unit: s, source: "coasting down (the mismatch world 0.12, the model 0.079)"}
current_ref: {value: 5.3, unit: A, source: "battery current at thrust_ref_speed (the model: 4.9 A at 2800 rpm)"}
current_exponent: {value: 1.9, unit: "-", source: "I ~ Omega^1.9 (the mismatch world 1.7)"}
motor_voltage: {value: 5.3, unit: V, source: "effective voltage at the motor, a more worn pack (the model 5.47 V)"}

# --- internal-mass servo ----------------------------------------------------------------
servo_rate: {value: 160.0, unit: deg/s, source: "a slower micro servo (the model: 180 deg/s)"}
servo_tau: {value: 60.0, unit: ms, source: "servo position loop near the target (the model: 50 ms)"}

# --- body aerodynamics: drag off the other way, the centres of pressure 1 cm off ----------
cd_powered: {value: 0.92, unit: "-", source: "8 % below the model's 1.0 (the mismatch world: 10 % above)"}
cd_unpowered: {value: 0.66, unit: "-", source: "10 % above the model's 0.6 (the mismatch world: 10 % below)"}
cp_wl_powered: {value: 15.0, unit: cm, source: "1 cm above Table 1's 16 cm"}
cp_wl_unpowered: {value: 20.0, unit: cm, source: "1 cm below Table 1's 19 cm"}
aero_blend_speed: {value: 2000.0, unit: rpm, source: "C_D and CP reach the powered values at this rotor speed (the mismatch world 1500)"}
air_density: {value: 1.21, unit: kg/m^3, source: "a cooler day (the model: 1.2)"}

# --- cushion: a flatter, smaller pad with fewer vertices, a rounder cage -----------------
pad_vertices: {value: 151, unit: "-", source: "vertices of the pad's sunflower lattice (the mismatch world 199, the model 223)"}
pad_radius: {value: 5.8, unit: cm, source: "a smaller pad (the mismatch world 6.2 cm)"}
pad_curvature_radius: {value: 20.0, unit: cm, source: "a flatter paraboloid (the mismatch world 15 cm, the model's sphere 23 cm): rests 1.1 deg tilted with the mass at 180 deg"}
cage_exponent: {value: 2.0, unit: "-", source: "an elliptic cage profile (the mismatch world 2.5)"}

# --- contact: a linear foam, lossier, more friction ----------------------------------------
contact_force_ref: {value: 0.5, unit: N, source: "force of one pad vertex pressed 5 mm in: 100 N/m (the mismatch world 0.40 N)"}
contact_exponent: {value: 1.0, unit: "-", source: "a foam that does not stiffen with depth (linear Hunt-Crossley; the mismatch world 1.25)"}
contact_alpha: {value: 0.42, unit: s/m, source: "a lossier foam: the 1.2 m drop bounces 12.3 cm (paper D1: 14 cm simulated, 13 measured; the mismatch world 0.38, 13.6 cm)"}
friction_mu: {value: 3.3, unit: "-", source: "foam on a rougher carpet (the model: Table 1's 3.0)"}
