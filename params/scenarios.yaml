# Initial conditions and command profiles of the paper's scenarios (rotochute reproduce).
# Read by rotochute_sim/reproduce.py. The paper gives the drop height, the pulse widths,
# the rotor speeds and the internal-mass directions; the drop-test attitude and the
# flight-test command profile are not published and are CALIBRATED (bench/calibration_notes.md).
# --- drop test (section IV.A, Figs. 6-9): rotor off, internal mass fixed at psi_IM = 180 deg
drop_altitude: {value: 1.2, unit: m, source: "Section IV.A: dropped from 1.2 m (taken as the mass-center altitude)"}
drop_roll: {value: 0.0, unit: deg, source: "CALIBRATED (placeholder)"}
drop_pitch: {value: 0.0, unit: deg, source: "CALIBRATED (placeholder)"}
drop_p: {value: 0.0, unit: deg/s, source: "CALIBRATED (placeholder)"}
drop_q: {value: 0.0, unit: deg/s, source: "CALIBRATED (placeholder)"}
drop_psi_im: {value: 180.0, unit: deg, source: "Section IV: internal mass fixed at psi_IM = 180 deg in the validation tests"}
drop_t_end: {value: 2.5, unit: s, source: "Project choice: Figs. 6-9 span about 2.5 s"}
# --- flight test (section IV.B, Figs. 10-19): from rest, psi_IM = 180 deg, piecewise-constant rotor command
flight_psi_im: {value: 180.0, unit: deg, source: "Section IV: validation tests with psi_IM = 180 deg"}
flight_cmd_boost: {value: 2540.0, unit: rpm, source: "CALIBRATED (placeholder)"}
flight_t_boost: {value: 0.26, unit: s, source: "CALIBRATED (placeholder)"}
flight_cmd_hold: {value: 2540.0, unit: rpm, source: "CALIBRATED (placeholder)"}
flight_t_off: {value: 1.5, unit: s, source: "Section IV.B: pitch 'rapidly decreasing after 1.5 s while the vehicle is unpowered'; apex at 1.6 s"}
flight_t_end: {value: 3.0, unit: s, source: "Project choice: Figs. 10-19 end with the landing before 3 s"}
# --- hop sequence (section V, Fig. 20): each hop from rest, 1 s pulse
hop_rotor_speeds: {value: [2800.0, 3200.0, 3600.0, 4000.0], unit: rpm, source: "Section V: 2800, 3200, 3600, 4000 rpm"}
hop_psi_im: {value: [0.0, -90.0, 180.0, 90.0], unit: deg, source: "Section V: mass along I_1, -J_1, -I_1, J_1 (vehicle starts with yaw 0, so I_1 = I_B)"}
hop_pulse_width: {value: 1.0, unit: s, source: "Section V: w_p = 1 s"}
hop_t_end: {value: 4.0, unit: s, source: "Project choice: long enough for the 4000 rpm hop to land"}
# --- launch angle (section V): resting with the 6 g mass at d_IM = 6 cm
h0_psi_im: {value: [-90.0, 90.0], unit: deg, source: "Project choice: H0 = mean resting tilt with the mass along -J_1 and J_1 (hops 2 and 4): perpendicular to the bare body's 0.07 cm CG offset along I_B, so the tilt is the internal mass's own; the mean cancels the small asymmetry of the vertex lattice"}
settle_time: {value: 12.0, unit: s, source: "Project choice: the rocking on the cushion decays in ~10 s (integrator.settle_time = 2.5 s leaves a ~0.2 deg oscillation); every ground start of a scenario rests this long first"}
# --- trade study (section V, Fig. 21)
trade_rotor_speed: {value: 4000.0, unit: rpm, source: "Section V: 4000 rpm"}
trade_pulse_width: {value: 10.0, unit: s, source: "Section V: 10 s pulse"}
trade_psi_im: {value: 180.0, unit: deg, source: "Section V: Table 1 mass properties (psi_IM = 180 deg)"}
trade_t_end: {value: 16.0, unit: s, source: "Project choice: past the apex of the 10 s pulse"}
