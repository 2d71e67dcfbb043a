# Vertices of the convex hull used by the contact model.
# The paper gives 223 cushion vertices at 6.9 mm spacing but not their positions; the
# prototype is 25.4 cm tall with a 24.8 cm maximum cage diameter and is shaped to right
# itself. Project choice (documented in README "Model"): the hull is an ellipsoid of
# revolution through F (top) and the cushion bottom (WL 25.4 cm); the cushion is the
# bottom cap of it holding the 223 vertices (Fibonacci lattice, equal area per vertex
# = spacing^2 * sqrt(3)/2, i.e. a hexagonal 6.9 mm lattice); the carbon cage is rings of
# vertices from the cushion edge to the top, with the same contact constants.
cushion_vertices: {value: 223, unit: "-", source: "Section II.C: 223 vertices"}
vertex_spacing: {value: 6.9, unit: mm, source: "Section IV.A: 6.9 mm vertex spacing"}
cushion_bottom_wl: {value: 25.4, unit: cm, source: "CONVENTIONS.md: bottom of the cushion at WL 25.4 cm"}
cage_radius: {value: 12.4, unit: cm, source: "Section III.A: 24.8 cm maximum horizontal cage diameter"}
cushion_radius: {value: 23.0, unit: cm, source: "CALIBRATED (issue: reproduce) to H0 = 1.32 deg: resting tilt with the 6 g mass at d_IM = 6 cm (mean of psi_IM = +-90 deg after 12 s at rest) is 1.385/1.316 deg at 22.5 cm, 1.20/1.14 deg at 25 cm; 23 cm gives 1.32 deg. A flatter bottom pad than the 12.1 cm ellipsoid cap (3.0 deg tilt there)"}
cage_rings: {value: 10, unit: "-", source: "Project choice: rings of cage vertices from the cushion edge to the top"}
cage_vertices_per_ring: {value: 24, unit: "-", source: "Project choice"}
use_cage: {value: 1, unit: "-", source: "Project choice: 1 = cage vertices on (the vehicle can land on its side), 0 = the paper's 223 only"}
