# Goyal soft contact constants (Eqs. 20-40), per vertex at 6.9 mm spacing.
# Index 1: the polyurethane cushion (body vertices); index 2: the carpet (ground face).
k1n: {value: 212.0, unit: N/m, source: "Table 1 (12,120 N/m foam sample scaled to 6.9 mm vertex spacing, sec. IV.A)"}
k1t: {value: 212.0, unit: N/m, source: "Table 1"}
k2n: {value: 120.0, unit: N/m, source: "Table 1 (6800 N/m carpet sample scaled, sec. IV.A)"}
k2t: {value: 120.0, unit: N/m, source: "Table 1"}
c1n: {value: 0.5, unit: N*s/m, source: "Table 1 (drop-test stand, sec. IV.A)"}
c1t: {value: 0.5, unit: N*s/m, source: "Table 1"}
c2n: {value: 0.5, unit: N*s/m, source: "Table 1"}
c2t: {value: 0.5, unit: N*s/m, source: "Table 1"}
mu: {value: 3.0, unit: "-", source: "Table 1, foam on carpet (sec. IV.A)"}
