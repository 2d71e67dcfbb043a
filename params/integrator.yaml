# Integration: RK4 at the fixed dt (the ROS node needs a fixed rate; every contact step), and
# step control in flight (Dormand-Prince 5(4), whole multiples of dt, only while no hull vertex
# can reach the ground within the step: dynamics.run_schedule).
dt: {value: 0.5, unit: ms, source: "Convergence study (README, bench/convergence.py): halving it moves a hop apex and a drop bounce < 1 mm"}
settle_time: {value: 2.5, unit: s, source: "Project choice: time to settle on the cushion before a ground start"}
max_speed: {value: 200.0, unit: m/s, source: "Project choice: divergence guard, a state faster than this is a numerical blow-up"}
max_rate: {value: 2000.0, unit: rad/s, source: "Project choice: divergence guard on body rates"}
adaptive: {value: 1, unit: "-", source: "Project choice: larger steps under an error estimate in flight (1), or the fixed dt throughout (0)"}
adaptive_max_step: {value: 40.0, unit: ms, source: "Project choice (bench/convergence.py): a quarter of the rotor lag tau (0.17 s), well inside Dormand-Prince's stability bound (~3.3 tau); larger steps gain little while the 500 Hz recording costs one evaluation per frame"}
adaptive_rtol: {value: 1.0e-7, unit: "-", source: "Project choice (bench/convergence.py): with the tolerances below a 3200 rpm hop's apex and touchdown point stay within 1 mm of fixed 0.25 ms steps"}
adaptive_atol_length: {value: 1.0e-6, unit: m, source: "Project choice (bench/convergence.py): local error per step on the mass-center position"}
adaptive_atol_angle: {value: 1.0e-6, unit: rad, source: "Project choice (bench/convergence.py): attitude (quaternion), tip-path-plane lag, rotor phase, internal-mass angle"}
adaptive_atol_speed: {value: 1.0e-5, unit: m/s, source: "Project choice (bench/convergence.py): body velocities"}
adaptive_atol_rate: {value: 1.0e-5, unit: rad/s, source: "Project choice (bench/convergence.py): body rates and rotor speed"}
adaptive_atol_charge: {value: 1.0e-5, unit: C, source: "Project choice: battery charge drawn (a hop draws ~4 C)"}
