# Fixed-step integration (the ROS node needs a fixed rate).
dt: {value: 0.5, unit: ms, source: "Convergence study (README, bench/convergence.py): halving it moves a hop apex and a drop bounce < 1 mm"}
settle_time: {value: 2.5, unit: s, source: "Project choice: time to settle on the cushion before a ground start"}
max_speed: {value: 200.0, unit: m/s, source: "Project choice: divergence guard, a state faster than this is a numerical blow-up"}
max_rate: {value: 2000.0, unit: rad/s, source: "Project choice: divergence guard on body rates"}
adaptive: {value: 1, unit: "-", source: "Project choice: larger steps under an error estimate in flight (1), or the fixed dt throughout (0)"}
