# Futaba radio link (transmitter -> 2.4 GHz link -> micro-receiver -> ESC / servo).
# The paper (section III.A) only says the prototype "is remotely controlled using a
# Futaba radio and a micro-receiver"; every timing number below is an assumption
# typical of Futaba 2.4 GHz systems, stated as such. Read by rotochute_sim/radio.py
# (FutabaLink). The internal-mass servo's own dynamics (rate limit, travel) live in
# params/rotor.yaml (servo_rate, servo_tau, servo_travel), read by the model.
frame_period: {value: 14, unit: ms, source: "assumption: Futaba FASST multi-channel frame of 14 ms (paper gives no link timing)"}
frame_phase: {value: 0, unit: ms, source: "assumption: frames sampled at t = frame_phase + k * frame_period from t = 0"}
quantization_steps: {value: 2048, unit: "-", source: "assumption: Futaba 2048-step (11-bit) channel resolution; step = channel span / 2048"}
latency: {value: 28, unit: ms, source: "assumption: two frames (2 x 14 ms) end-to-end from stick sampling to receiver output, typical of 2.4 GHz hobby links; paper gives none"}
failsafe_time: {value: 1.0, unit: s, source: "assumption: receiver failsafe after 1 s without commands (Futaba preset failsafe: throttle to 0, servo holds)"}
rotor_speed_min: {value: 0, unit: rpm, source: "throttle low = motor off (CONVENTIONS.md section 3: 0 = motor off)"}
rotor_speed_max: {value: 4500, unit: rpm, source: "assumption: full throttle a margin above the highest rotor speed the paper uses (4000 rpm, section V, Figs. 20-21)"}
servo_min: {value: -180, unit: deg, source: "section III.A: internal mass rotates +-180 deg about the body perimeter"}
servo_max: {value: 180, unit: deg, source: "section III.A: internal mass rotates +-180 deg about the body perimeter"}
servo_initial: {value: 180, unit: deg, source: "section III.A / Table 1: psi_IM = 180 deg of the validation tests; servo position before the first command"}
