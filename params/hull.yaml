# Vertices of the convex hull used by the contact model.
# The paper gives 223 cushion vertices at 6.9 mm spacing but not their positions; the
# prototype is 25.4 cm tall with a 24.8 cm maximum cage diameter and is shaped to right
# itself. Project choice (documented in README "Model"): the cushion is a foam pad of
# revolution under the cage: a wide sphere at the centre (where it rests) and a rounded
# rim, holding the 223 vertices (Fibonacci lattice, equal area per vertex = spacing^2 *
# sqrt(3)/2, i.e. a hexagonal 6.9 mm lattice). The carbon cage is an ellipsoid of
# revolution through F (top) and the cushion bottom (WL 25.4 cm), with rings of vertices
# from the cushion edge to the top, with the same contact constants.
cushion_vertices: {value: 223, unit: "-", source: "Section II.C: 223 vertices"}
vertex_spacing: {value: 6.9, unit: mm, source: "Section IV.A: 6.9 mm vertex spacing"}
cushion_bottom_wl: {value: 25.4, unit: cm, source: "docs/CONVENTIONS.md: bottom of the cushion at WL 25.4 cm"}
cage_radius: {value: 12.4, unit: cm, source: "Section III.A: 24.8 cm maximum horizontal cage diameter"}
cushion_radius: {value: 23.0, unit: cm, source: "CALIBRATED to H0 = 1.32 deg: radius of the cushion centre, where the vehicle rests (the resting patch is ~2 cm across); 22.5 cm gives 1.35 deg, 25 cm 1.17 deg"}
cushion_flat_radius: {value: 2.2, unit: cm, source: "CALIBRATED with the rim to D1 (drop bounce): the centre sphere ends at this horizontal radius; a sphere alone (0) engages all 223 vertices at impact and damps the bounce to 10.6 cm (bench/calibration_notes.md)"}
cushion_rim_radius: {value: 4.0, unit: cm, source: "CALIBRATED to D1: the rounded rim of the foam pad, tangent to the centre; gives a 4.99 cm cap 1.66 cm high"}
cage_rings: {value: 10, unit: "-", source: "Project choice: rings of cage vertices from the cushion edge to the top"}
cage_vertices_per_ring: {value: 24, unit: "-", source: "Project choice"}
use_cage: {value: 1, unit: "-", source: "Project choice: 1 = cage vertices on (the vehicle can land on its side), 0 = the paper's 223 only"}
