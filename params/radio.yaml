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
# Teleop bridge (msg_bridges/teleop_bridge.py): how /cmd_vel and /joy drive the two channels.
teleop_hop_speed: {value: 2800, unit: rpm, source: "section V: first hop of the Fig. 20 sequence (2800 rpm)"}
teleop_hop_pulse: {value: 1.0, unit: s, source: "section V: pulse width w_p = 1 s of every Fig. 20 hop"}
teleop_cmd_vel_full_scale: {value: 0.5, unit: m/s, source: "teleop_twist_keyboard default speed 0.5: key i gives the full hop speed"}
teleop_turn_full_scale: {value: 1.0, unit: rad/s, source: "teleop_twist_keyboard default turn 1.0: keys j/l give one full psi step"}
teleop_psi_step: {value: 15, unit: deg, source: "project choice: internal-mass direction change per j/l key press at full-scale turn"}
teleop_publish_rate: {value: 50, unit: Hz, source: "project choice: commands repeated well inside the 1 s radio failsafe"}
teleop_joy_throttle_axis: {value: 2, unit: "-", source: "project choice: USB Futaba-style transmitter, mode 2 (axes 0 aileron, 1 elevator, 2 throttle, 3 rudder)"}
teleop_joy_aileron_axis: {value: 0, unit: "-", source: "project choice: see teleop_joy_throttle_axis"}
teleop_joy_elevator_axis: {value: 1, unit: "-", source: "project choice: see teleop_joy_throttle_axis"}
teleop_joy_hop_button: {value: 0, unit: "-", source: "project choice: first button (switch) triggers one hop pulse"}
teleop_joy_rotor_speed_max: {value: 4000, unit: rpm, source: "section V: highest rotor speed of Figs. 20-21 at full throttle stick"}
teleop_joy_throttle_centred: {value: 0, unit: "-", source: "project choice: 0 = Futaba non-centring throttle (stick -1..+1 -> 0..max); 1 = spring-centred gamepad stick (0..+1 -> 0..max)"}
teleop_joy_direction_deadband: {value: 0.5, unit: "-", source: "project choice: right-stick deflection below which psi_IM holds"}
teleop_joy_timeout: {value: 0.5, unit: s, source: "project choice: /joy silent this long (joy_node repeats at 20 Hz) -> joystick throttle 0"}
teleop_joy_enable_button: {value: 4, unit: "-", source: "project choice: enable (deadman) button, as teleop_twist_joy's enable_button (4 = left shoulder of an Xbox pad; map a transmitter switch to it)"}
teleop_joy_require_enable: {value: 1, unit: "-", source: "project choice: 1 = /joy acts only while the enable button is held (teleop_twist_joy behaviour); 0 = always"}
