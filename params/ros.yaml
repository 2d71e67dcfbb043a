# ROS 2 nodes (rotochute_sim/nodes/sim_node.py, estimator_node.py): pacing and publishing.
# Marker rate, noise and occlusion come from params/vicon.yaml; the radio link from radio.yaml.
real_time_factor: {value: 1.0, unit: "-", source: "project choice: simulated s per wall s of sim_node (0 = as fast as possible)"}
state_publish_rate: {value: 100.0, unit: Hz, source: "project choice: rate of /rotochute/pose, twist, rotor_speed (markers and /clock go at the Vicon frame rate)"}
warn_throttle: {value: 2.0, unit: s, source: "project choice: one warning of a kind per this many seconds"}
clock_timeout: {value: 5.0, unit: s, source: "project choice: wall time without /clock after which hop-sequence on sim time gives up (simulator gone), motor off"}
physics_rate: {value: 1000.0, unit: Hz, source: "issue 4: sim_node physics tick 1 kHz; each tick is integrated in substeps no longer than integrator.dt (0.5 ms)"}
viewer_rate: {value: 10.0, unit: Hz, source: "project choice: rate of /rotochute/vehicle_markers and /rotochute/path (what a viewer redraws)"}
path_length: {value: 3000, unit: "-", source: "project choice: poses kept in /rotochute/path (5 min of flight at viewer_rate)"}
