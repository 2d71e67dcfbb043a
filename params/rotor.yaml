# Rotor, motor, power and battery. The paper fitted thrust, current and voltage curves to
# rotor test-stand data (10.2-38.1 cm above ground, up to 2100 rpm, extrapolated to
# 4000 rpm) that it does not publish: the numbers here are CALIBRATED so the project
# reproduces the paper's reported results (rotochute reproduce; README "Calibration").
# Thrust out of ground effect: T = thrust_lin * Omega + thrust_quad * Omega^2.
thrust_lin: {value: 0.49e-3, unit: N/rpm, source: "CALIBRATED (issue: reproduce, rotochute_sim/calibrate.py stage joint): least squares of H1-H4, T1, F1, F3, F4, F7 over thrust_lin, thrust_quad, motor_tau_up and the flight-test command; T_OGE = 1.26 N at 2540 rpm, 1.40 N at 2800, 2.01 N at 4000 rpm (weight 0.894 N); in ground effect at rest x1.045"}
thrust_quad: {value: 0.003e-6, unit: N/rpm^2, source: "CALIBRATED (same fit): the hop altitudes H1-H4 grow less than linearly with rotor speed (1.07, 1.83, 2.55, 3.11 m), so the fit drives the quadratic term to ~0; the paper extrapolated its fitted curve from 2100 to 4000 rpm, its shape above 2100 rpm is unknown"}
# Ground effect, Cheeseman & Bennett (1955): T_IGE/T_OGE = 1/(1 - ge_strength (R/4h)^2),
# h = rotor hub height above the ground; h is floored at ge_min_height_ratio * R.
ge_strength: {value: 1.0, unit: "-", source: "Cheeseman & Bennett 1955 (published size: 1.0)"}
ge_min_height_ratio: {value: 0.5, unit: "-", source: "Project choice: floor of h/R keeping the formula finite (factor <= 1.33)"}
# Motor + ESC: first-order response of rotor speed to the commanded speed.
motor_tau_up: {value: 0.35, unit: s, source: "CALIBRATED (same fit): spin-up time constant; the 1 s hops reach 94 % of the commanded speed (paper: rotor speed ramped up), a coaxial rotor pair with gearing on one small brushed motor; 0.08 s overshoots H1-H4 by 50-75 %"}
motor_tau_down: {value: 0.20, unit: s, source: "Project choice (not fitted): coast-down of the rotor with the motor off, aerodynamic drag only; slower than a powered spin-up would be for a small brushed motor with its gearing"}
# Battery current while powered: I = current_0 + current_lin * Omega + current_quad * Omega^2.
current_0: {value: 0.0, unit: A, source: "CALIBRATED (calibrate.py stage current, least squares of F5 and B1-B4): the fit gives 6.6e-5 A, i.e. no offset"}
current_lin: {value: 1.44e-3, unit: A/rpm, source: "CALIBRATED (same fit): with current_quad, 4.1 A at 2400 rpm, 4.9 A at 2800 rpm, 7.5 A at 4000 rpm; charge per 1 s hop 3.13, 3.65, 4.19, 4.74 C gives B1-B4"}
current_quad: {value: 0.1067e-6, unit: A/rpm^2, source: "CALIBRATED (same fit)"}
battery_voltage: {value: 5.47, unit: V, source: "CALIBRATED (same fit, to F5 = 22.2 W at the 0.26 s peak): the paper computes power from the measured motor current and the voltage ACROSS THE MOTOR, so this is the effective motor voltage at the ESC output of the 2S (7.4 V) pack, not the pack voltage; charge (B1-B4) depends on current only"}
battery_capacity: {value: 250.0, unit: mAh, source: "Section V: 250 mAh lithium polymer pack"}
# Internal-mass servo (micro servo and gear train, +-180 deg).
servo_rate: {value: 180.0, unit: deg/s, source: "Project choice: micro servo through a reduction gear train"}
servo_tau: {value: 0.05, unit: s, source: "Project choice: servo position-loop time constant near the target"}
servo_travel: {value: 180.0, unit: deg, source: "Section III.A: the internal mass rotates +-180 deg"}
