# Trial planning (rotochute plan): the lab the next flight must fit in, the menu of flights
# the vehicle can fly and the lab can record, and the floors a predicted difference is judged
# against. Read by rotochute_sim/analysis/plan/.
# --- the lab
room_length: {value: 6.0, unit: m, source: "Project choice: the floor a small Vicon volume covers (override with --room LxWxH)"}
room_width: {value: 6.0, unit: m, source: "Project choice: as room_length; the vehicle starts at the centre"}
room_height: {value: 3.5, unit: m, source: "Project choice: a lab ceiling; the paper's highest hop (H4, 4000 rpm) reaches 3.11 m"}
ceiling_margin: {value: 0.3, unit: m, source: "Project choice: the top of the cage (about 0.2 m above the mass center) plus a margin"}
wall_margin: {value: 0.3, unit: m, source: "Project choice: the cage radius (0.125 m) plus a margin for tracking at the volume's edge"}
charge_per_flight: {value: 5.0, unit: mAh, source: "Project choice: one planned flight may use 2 % of the 250 mAh pack (a hop uses about 0.9 mAh, Fig. 20 / B1)"}
tip_over_deg: {value: 45.0, unit: deg, source: "Project choice: a launch that tilts beyond 45 deg while the rotor drives it is a tip-over, not a hop"}
# --- the menu (section 'What to fly next' of the README)
hop_rpm: {value: [2400.0, 2800.0, 3200.0, 3600.0, 4000.0], unit: rpm, source: "Section V: the hop speeds 2800-4000 rpm, and one below"}
hop_pulse: {value: [0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.6, 2.0, 2.5], unit: s, source: "Project choice: pulse widths around the paper's 1 s pulses, and long climbs for a high lab (--room): a climb-dependent thrust change grows with the climb rate"}
hop_psi: {value: [0.0, 90.0, 180.0, 270.0], unit: deg, source: "Section V: the internal mass along I_1, J_1, -I_1, -J_1"}
step_rpm_high: {value: [3400.0, 3800.0, 4200.0], unit: rpm, source: "Project choice: a boost like the flight test's (3762 rpm, params/scenarios.yaml)"}
step_time: {value: [0.2, 0.35, 0.5], unit: s, source: "Project choice: boost durations around the flight test's 0.28 s"}
step_rpm_low: {value: [1800.0, 2200.0, 2600.0], unit: rpm, source: "Project choice: held throttles around the flight test's 1935 rpm"}
step_total: {value: [0.9, 1.3, 1.8, 2.4], unit: s, source: "Project choice: power on for about the flight test's 1.36 s, and longer: a held throttle below hover after the boost descends under power, where a climb-dependent thrust change reverses its sign"}
drop_altitude: {value: [0.6, 0.9, 1.2, 1.5, 1.8], unit: m, source: "Section IV.A: the 1.2 m drop, and heights around it a hand can release from"}
drop_roll: {value: [0.0, 10.0, 25.0], unit: deg, source: "Project choice: tilted releases excite roll/pitch on impact"}
drop_pitch: {value: [0.0, 15.0], unit: deg, source: "Project choice: as drop_roll"}
tail: {value: 1.5, unit: s, source: "Project choice: recorded after the motor is cut (a landing and its first rocking)"}
drop_duration: {value: 1.5, unit: s, source: "Project choice: a fall from 1.8 m takes 0.6 s; the rest is the bounce"}
psi_default: {value: 180.0, unit: deg, source: "Section IV: validation flights hold psi_IM = 180 deg"}
# --- floors
marker_noise: {value: 0.5, unit: mm, source: "Section IV: Vicon marker noise about 0.5 mm (also params/vicon.yaml)"}
rotor_speed_noise: {value: 12.0, unit: rpm, source: "Measured (2026-12-24): the estimator's rotor speed from the rotor markers g4, g5 (0.5 mm marker noise, 500 Hz) against the mismatch world's truth over a 2800 rpm hop: 10.3 rpm RMS, 11.7 rpm while the rotor spins; correlation 0.16 at the plan's 10 ms spacing. Counted where the flown trials measure the rotor speed and diagnose judges it"}
chaos_roll: {value: 0.3, unit: deg, source: "Project choice: a start that differs by 0.3 deg of roll from the same flight measures the landing chaos floor"}
misfit_rpm_band: {value: 400.0, unit: rpm, source: "Project choice: a flown trial vouches for the model within a band this wide around its rotor speed (the thrust curve between two hops 400 rpm apart is checked by both); a flight at another speed is judged against the worst misfit of the flown trials"}
record_dt: {value: 0.01, unit: s, source: "Project choice: predictions compared at 100 Hz"}
