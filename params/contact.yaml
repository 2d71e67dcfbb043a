# Goyal soft contact constants (Eqs. 20-40), per vertex at 6.9 mm spacing.
# Index 1: the polyurethane cushion (body vertices); index 2: the carpet (ground face).
k1n: {value: 212.0, unit: N/m, source: "Table 1 (12,120 N/m foam sample scaled to 6.9 mm vertex spacing, sec. IV.A)", range: [100.0, 450.0], range_reason: "a foam sample scaled to the vertex spacing (sec. IV.A); foam stiffness varies x2 with strain rate, temperature and wear"}
k1t: {value: 212.0, unit: N/m, source: "Table 1"}
k2n: {value: 120.0, unit: N/m, source: "Table 1 (6800 N/m carpet sample scaled, sec. IV.A)", range: [50.0, 250.0], range_reason: "a carpet sample scaled (sec. IV.A); carpets differ x2"}
k2t: {value: 120.0, unit: N/m, source: "Table 1"}
c1n: {value: 0.5, unit: N*s/m, source: "Table 1 (drop-test stand, sec. IV.A)", range: [0.1, 2.0], range_reason: "drop-test stand fit (sec. IV.A); foam damping varies several-fold with impact speed"}
c1t: {value: 0.5, unit: N*s/m, source: "Table 1"}
c2n: {value: 0.5, unit: N*s/m, source: "Table 1", range: [0.1, 2.0], range_reason: "as c1n, for the carpet"}
c2t: {value: 0.5, unit: N*s/m, source: "Table 1"}
mu: {value: 3.0, unit: "-", source: "Table 1, foam on carpet (sec. IV.A)", range: [0.5, 5.0], range_reason: "foam on carpet (sec. IV.A); 0.5 (smooth floor) to 5 (pile that grips the foam)"}
