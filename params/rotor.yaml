# Rotor, motor, power and battery. The paper fitted thrust, current and voltage curves to
# rotor test-stand data (10.2-38.1 cm above ground, up to 2100 rpm, extrapolated to
# 4000 rpm) that it does not publish: the numbers here are CALIBRATED so the project
# reproduces the paper's reported results (rotochute reproduce; README "Calibration").
# Thrust out of ground effect: T = thrust_lin * Omega + thrust_quad * Omega^2.
thrust_lin: {value: 0.4206e-3, unit: N/rpm, source: "CALIBRATED (issue: every row within 15 %; rotochute_sim/calibrate.py stage all, full resolution, power=3): least squares of F1-F7, H1-H8, B1-B8, T1 over the thrust curve, motor_tau_up/down, ge_strength, the flight-test command and the hop ramp; T_OGE = 1.28 N at 2540 rpm, 1.43 N at 2800, 2.19 N at 4000 rpm (weight 0.894 N), rising with speed; x1.050 in ground effect at rest (hub 12.7 cm above the ground)"}
thrust_quad: {value: 0.0320e-6, unit: N/rpm^2, source: "CALIBRATED (same fit): small quadratic term (18 % of the thrust at 2800 rpm); the hop altitudes H1-H4 grow less than linearly with rotor speed while T1 needs 2.2 N at 4000 rpm; the paper extrapolated its fitted curve from 2100 to 4000 rpm, its shape above 2100 rpm is unknown"}
# Ground effect, Cheeseman & Bennett (1955): T_IGE/T_OGE = 1/(1 - ge_strength (R/4h)^2),
# h = rotor hub height above the ground; h is floored at ge_min_height_ratio * R.
ge_strength: {value: 1.073, unit: "-", source: "CALIBRATED (same fit, bounds 0.8-1.5): Cheeseman & Bennett 1955 with a 7 % larger coefficient (published size 1.0); the paper measured thrust 10.2-38.1 cm above the ground and fitted its own ground-effect curve, not published. Moves F4 (thrust peak in ground effect) and the lift-off time"}
ge_min_height_ratio: {value: 0.5, unit: "-", source: "Project choice: floor of h/R keeping the formula finite (factor <= 1.33)"}
# Motor + ESC: first-order response of rotor speed to the commanded speed.
motor_tau_up: {value: 0.29, unit: s, source: "CALIBRATED (same fit, bounds 0.05-0.4): spin-up time constant of one small brushed motor driving the geared coaxial pair (Air Hogs Reflex transmission); the 1 s hops reach 96 % of the commanded speed (paper: rotor speed ramped up); 0.08 s overshoots H1-H4 by 72-109 % at the T1 thrust"}
motor_tau_down: {value: 0.079, unit: s, source: "CALIBRATED (same fit, bounds 0.05-0.4): coast-down after the power cut; sets how much thrust the tilted rotor still gives between the cut and the apex, hence H5-H8 (0.2 s: H5-H8 +17..+46 %, H1-H4 +6..+27 %). Estimate for light toy rotors: tau ~ I Omega^2 / P_shaft = 1.5e-5 kg m^2 (4 blades of ~1 g at 10.6 cm) x 266^2 / ~11 W = 0.1 s, faster with gear friction or an ESC brake; not measured in the paper"}
# Battery current while powered: I = current_0 + current_lin * Omega + current_quad * Omega^2.
current_0: {value: 0.0, unit: A, source: "CALIBRATED (calibrate.py stage current, least squares of F5 and B1-B4): the fit gives 6.6e-5 A, i.e. no offset"}
current_lin: {value: 1.44e-3, unit: A/rpm, source: "CALIBRATED (same fit): with current_quad, 4.1 A at 2400 rpm, 4.9 A at 2800 rpm, 7.5 A at 4000 rpm; charge per 1 s ramped hop 3.25, 3.79, 4.35, 4.92 C gives B1-B4 (-3..-4 %; not refitted)"}
current_quad: {value: 0.1067e-6, unit: A/rpm^2, source: "CALIBRATED (same fit)"}
battery_voltage: {value: 5.47, unit: V, source: "CALIBRATED (same fit, to F5 = 22.2 W at the 0.26 s peak): the paper computes power from the measured motor current and the voltage ACROSS THE MOTOR, so this is the effective motor voltage at the ESC output of the 2S (7.4 V) pack, not the pack voltage; charge (B1-B4) depends on current only"}
battery_capacity: {value: 250.0, unit: mAh, source: "Section V: 250 mAh lithium polymer pack"}
# Internal-mass servo (micro servo and gear train, +-180 deg).
servo_rate: {value: 180.0, unit: deg/s, source: "Project choice: micro servo through a reduction gear train"}
servo_tau: {value: 0.05, unit: s, source: "Project choice: servo position-loop time constant near the target"}
servo_travel: {value: 180.0, unit: deg, source: "Section III.A: the internal mass rotates +-180 deg"}
