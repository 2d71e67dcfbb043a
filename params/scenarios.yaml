# Initial conditions and command profiles of the paper's scenarios (rotochute reproduce).
# Read by rotochute_sim/reproduce.py. The paper gives the drop height, the pulse widths,
# the rotor speeds and the internal-mass directions; the drop-test attitude and the
# flight-test command profile are not published and are CALIBRATED (bench/calibration_notes.md).
# --- drop test (section IV.A, Figs. 6-9): rotor off, internal mass fixed at psi_IM = 180 deg
drop_altitude: {value: 1.2, unit: m, source: "Section IV.A: dropped from 1.2 m (taken as the mass-center altitude)"}
drop_roll: {value: 1.5, unit: deg, source: "CALIBRATED (grid over roll -3..3 x pitch -6..6 deg with the flat-centre cushion, bench/calibration_notes.md): release roll that gives the peaks after impact D2, D3; the paper gives no release attitude"}
drop_pitch: {value: 0.0, unit: deg, source: "CALIBRATED (grid over roll -3..2 deg, pitch -10..10 deg, q -40..40 deg/s, bench/calibration_notes.md): level release is the best pitch; the peaks are very sensitive to the release (pitch -1.5 deg gives D3 = 1.6 deg)"}
drop_p: {value: 0.0, unit: deg/s, source: "Project choice: released without spin (rates did not improve D1-D3 in the search)"}
drop_q: {value: 0.0, unit: deg/s, source: "Project choice: released without spin"}
drop_psi_im: {value: 180.0, unit: deg, source: "Section IV: internal mass fixed at psi_IM = 180 deg in the validation tests"}
drop_t_end: {value: 2.5, unit: s, source: "Project choice: Figs. 6-9 span about 2.5 s"}
# --- flight test (section IV.B, Figs. 10-19): from rest, psi_IM = 180 deg, piecewise-constant rotor command
flight_psi_im: {value: 180.0, unit: deg, source: "Section IV: validation tests with psi_IM = 180 deg"}
flight_cmd_boost: {value: 3762.0, unit: rpm, source: "CALIBRATED (calibrate.py stage all, jointly with the thrust curve and motor): throttle at the start, within the radio range 0-4500 rpm; with motor_tau_up 0.29 s the rotor reaches ~2330 rpm at t_boost, where thrust and power peak (paper: peak at 0.26 s, rotor ramps up to 2540 rpm)"}
flight_t_boost: {value: 0.2815, unit: s, source: "CALIBRATED (same fit): throttle backed off at 0.2815 s; the paper puts the thrust and power peak at 0.26 s"}
flight_cmd_hold: {value: 1935.0, unit: rpm, source: "CALIBRATED (same fit): held throttle after the boost; thrust levels off near the weight and w plateaus at -0.9 m/s (F7)"}
flight_t_off: {value: 1.3605, unit: s, source: "CALIBRATED (same fit): power cut; the apex is then 69 cm at 1.47 s (F1, measured 77 cm at 1.6 s) and body u reaches -1.49 m/s (F6)"}
flight_t_end: {value: 3.0, unit: s, source: "Project choice: Figs. 10-19 end with the landing before 3 s"}
# --- hop sequence (section V, Fig. 20): each hop from rest, 1 s pulse "ramped up to" the hop speed
hop_rotor_speeds: {value: [2800.0, 3200.0, 3600.0, 4000.0], unit: rpm, source: "Section V: 2800, 3200, 3600, 4000 rpm"}
hop_psi_im: {value: [0.0, -90.0, 180.0, 90.0], unit: deg, source: "Section V: mass along I_1, -J_1, -I_1, J_1 (vehicle starts with yaw 0, so I_1 = I_B)"}
hop_pulse_width: {value: 1.0, unit: s, source: "Section V: w_p = 1 s"}
hop_ramp_times: {value: [0.0, 0.234], unit: s, source: "CALIBRATED (calibrate.py stage all): section V says the rotor speed was ramped up to 2800..4000 rpm over the 1 s pulse without the profile; a two-step throttle ramp, the second step at 0.234 s (the pulse ends at hop_pulse_width, the trade study uses the same ramp)"}
hop_ramp_levels: {value: [0.877, 1.0], unit: "-", source: "CALIBRATED (same fit): command as a fraction of the hop rotor speed from each hop_ramp_times entry on: 87.7 % for the first 0.234 s, then 100 %"}
hop_t_end: {value: 4.0, unit: s, source: "Project choice: long enough for the 4000 rpm hop to land"}
# --- launch angle (section V): resting with the 6 g mass at d_IM = 6 cm
h0_psi_im: {value: [-90.0, 90.0], unit: deg, source: "Project choice: H0 = mean resting tilt with the mass along -J_1 and J_1 (hops 2 and 4): perpendicular to the bare body's 0.07 cm CG offset along I_B, so the tilt is the internal mass's own; the mean cancels the small asymmetry of the vertex lattice"}
# --- trade study (section V, Fig. 21)
trade_rotor_speed: {value: 4000.0, unit: rpm, source: "Section V: 4000 rpm"}
trade_pulse_width: {value: 10.0, unit: s, source: "Section V: 10 s pulse"}
trade_psi_im: {value: 180.0, unit: deg, source: "Section V: Table 1 mass properties (psi_IM = 180 deg)"}
trade_t_end: {value: 16.0, unit: s, source: "Project choice: past the apex of the 10 s pulse"}
