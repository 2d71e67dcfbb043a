# Rotor, motor, power and battery. The paper fitted thrust, current and voltage curves to
# rotor test-stand data (10.2-38.1 cm above ground, up to 2100 rpm, extrapolated to
# 4000 rpm) that it does not publish: the numbers here are CALIBRATED so the project
# reproduces the paper's reported results (rotochute reproduce; README "Calibration").
# Thrust out of ground effect: T = thrust_lin * Omega + thrust_quad * Omega^2.
thrust_lin: {value: 0.295e-3, unit: N/rpm, source: "Calibrated (issue 3) to F4, F7, H1-H4, T1; rising with rotor speed"}
thrust_quad: {value: 0.0512e-6, unit: N/rpm^2, source: "Calibrated (issue 3)"}
# Ground effect, Cheeseman & Bennett (1955): T_IGE/T_OGE = 1/(1 - ge_strength (R/4h)^2),
# h = rotor hub height above the ground; h is floored at ge_min_height_ratio * R.
ge_strength: {value: 1.0, unit: "-", source: "Cheeseman & Bennett 1955 (published size: 1.0)"}
ge_min_height_ratio: {value: 0.5, unit: "-", source: "Project choice: floor of h/R keeping the formula finite (factor <= 1.33)"}
# Motor + ESC: first-order response of rotor speed to the commanded speed.
motor_tau_up: {value: 0.08, unit: s, source: "Calibrated (issue 3): spin-up time constant of a small brushed motor with rotor inertia"}
motor_tau_down: {value: 0.20, unit: s, source: "Calibrated (issue 3): coast-down with the motor off (aerodynamic drag only)"}
# Battery current while powered: I = current_0 + current_lin * Omega + current_quad * Omega^2.
current_0: {value: 0.0, unit: A, source: "Calibrated (issue 3)"}
current_lin: {value: 1.105e-3, unit: A/rpm, source: "Calibrated (issue 3) to F5 and B1-B4"}
current_quad: {value: 0.0301e-6, unit: A/rpm^2, source: "Calibrated (issue 3)"}
battery_voltage: {value: 7.4, unit: V, source: "Calibrated (issue 3): the 22.2 W peak and the hop counts imply a 2S pack (7.4 V) at ~3 A"}
battery_capacity: {value: 250.0, unit: mAh, source: "Section V: 250 mAh lithium polymer pack"}
# Internal-mass servo (micro servo and gear train, +-180 deg).
servo_rate: {value: 180.0, unit: deg/s, source: "Project choice: micro servo through a reduction gear train"}
servo_tau: {value: 0.05, unit: s, source: "Project choice: servo position-loop time constant near the target"}
servo_travel: {value: 180.0, unit: deg, source: "Section III.A: the internal mass rotates +-180 deg"}
