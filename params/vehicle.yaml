# Mass properties, geometry and aerodynamics of the hopping rotochute prototype.
# Table 1 of the paper, in the paper's units. Positions are [SL, BL, WL] from the
# reference point F (top of the vehicle on its axis), body axes, WL growing downward.
# Table 1 holds the mass properties WITH the 6 g internal mass at d_IM = 6 cm,
# psi_IM = 180 deg (CONVENTIONS.md section 1).
mass: {value: 91.1, unit: g, source: "Table 1"}
cg_F: {value: [-0.33, 0.0, 20.0], unit: cm, source: "Table 1, SL/BL/WL F->CG"}
inertia_diag: {value: [4011.0, 4292.0, 1013.0], unit: g*cm^2, source: "Table 1, I_XX, I_YY, I_ZZ about the mass center"}
inertia_products: {value: [0.0, 70.0, 0.0], unit: g*cm^2, source: "Table 1, I_XY, I_XZ, I_YZ as matrix elements of [I] (CONVENTIONS.md)"}
internal_mass: {value: 6.0, unit: g, source: "Section V and III.A: 6 g internal mass"}
internal_mass_d_ref: {value: 6.0, unit: cm, source: "Table 1 / section III.A: d_IM of the validation tests"}
internal_mass_psi_ref: {value: 180.0, unit: deg, source: "Section III.A: psi_IM of the validation tests"}
P_F: {value: [0.0, 0.0, 22.0], unit: cm, source: "Table 1, SL/BL/WL F->P"}
rotor_hub_F: {value: [0.0, 0.0, 12.7], unit: cm, source: "Table 1, SL/BL/WL F->R"}
cp_lateral_F: {value: [0.0, 0.0], unit: cm, source: "Table 1, SL/BL F->CP"}
cp_wl_powered: {value: 16.0, unit: cm, source: "Table 1, WL F->CP powered flight"}
cp_wl_unpowered: {value: 19.0, unit: cm, source: "Table 1, WL F->CP unpowered flight"}
cd_powered: {value: 1.0, unit: "-", source: "Table 1, C_D powered flight"}
cd_unpowered: {value: 0.6, unit: "-", source: "Table 1, C_D unpowered flight"}
damping_coeffs: {value: [-0.3, -0.3, -0.3], unit: "-", source: "Table 1, C_lp, C_mq, C_nr"}
ref_diameter: {value: 25.4, unit: cm, source: "Table 1, D"}
ref_area: {value: 506.7, unit: cm^2, source: "Table 1, S"}
rotor_lag_tau: {value: 0.17, unit: s, source: "Table 1, tau (section IV.B video of the tip-path plane)"}
rotor_radius: {value: 10.6, unit: cm, source: "Section III.A: blade radius 10.6 cm"}
height: {value: 25.4, unit: cm, source: "Section III.A: prototype height"}
