# Command profiles published by `rotochute hop-sequence` and reused by the model
# (rotochute_sim/profiles.py). Fig. 20 of the paper (section V): four hops, each a 1 s
# rotor pulse, the internal mass turned before each hop and held during it.
fig20_rotor_speed: {value: [2800, 3200, 3600, 4000], unit: rpm, source: "Section V / Fig. 20: rotor speed of hops 1-4"}
fig20_psi_im: {value: [0, -90, 180, 90], unit: deg, source: "Section V / Fig. 20: internal mass along I_1, -J_1, -I_1, J_1 before hops 1-4 (psi_IM in body axes, body yaw ~0 at rest)"}
fig20_pulse_width: {value: 1.0, unit: s, source: "Section V: pulse width w_p = 1 s for every hop"}
fig20_servo_lead: {value: 1.5, unit: s, source: "project choice: internal mass commanded this long before each pulse (180 deg at rotor.yaml servo_rate 180 deg/s takes 1 s)"}
fig20_settle_time: {value: 15.0, unit: s, source: "project choice: time after each pulse for the fall (<= ~1 s from 3.1 m), landing and settling upright; the paper gives none. After hop 1 of Fig. 20 (2800 rpm) the model lands on its side, rights itself and rocks on the cushion: its body rate is still 190 deg/s 5 s after the pulse and under 10 deg/s at 13 s (measured 2026-12-25); a hop started while it rocks cannot be replayed from the record (analysis/replay: a start in contact)"}
csv_tail: {value: 3.0, unit: s, source: "project choice: hop-sequence keeps publishing this long after the last commands.csv row"}
