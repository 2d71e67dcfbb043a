# Simulated Vicon motion-capture system and the default body-fixed marker layout.
# Marker positions are [SL, BL, WL] from the reference point F (top of the vehicle on
# its axis), body axes, WL growing downward (docs/CONVENTIONS.md sections 1 and 2).
# The paper gives no marker coordinates; these are the project defaults and every
# trial states its own layout in trial.yaml.
g1: {value: [0.0, -6.0, 21.0], unit: cm, source: "docs/CONVENTIONS.md section 2: base marker, left"}
g2: {value: [6.0, 0.0, 21.0], unit: cm, source: "docs/CONVENTIONS.md section 2: base marker, front"}
g3: {value: [0.0, 6.0, 21.0], unit: cm, source: "docs/CONVENTIONS.md section 2: base marker, right"}
g6: {value: [0.0, 0.0, 0.5], unit: cm, source: "docs/CONVENTIONS.md section 2: marker on top of the cage"}
rotor_marker_radius: {value: 2.0, unit: cm, source: "docs/CONVENTIONS.md section 2: g4, g5 on the lower rotor shaft"}
rotor_marker_wl: {value: 14.0, unit: cm, source: "docs/CONVENTIONS.md section 2: WL of g4, g5"}
marker_diameter: {value: 9.0, unit: mm, source: "Paper section III.C: six 9-mm-diam markers"}
frame_rate: {value: 500.0, unit: Hz, source: "Project choice: nominal Vicon rate (cameras run up to 2000 frames/s, paper section III.B)"}
noise_sigma: {value: 0.5, unit: mm, source: "Project choice: per-axis Gaussian marker noise"}
occlusion_rate: {value: 0.0, unit: "-", source: "Project choice: probability a marker is occluded in a frame"}
