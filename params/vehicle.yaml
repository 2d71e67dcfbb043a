# Mass properties, geometry and aerodynamics of the hopping rotochute prototype.
# Table 1 of the paper, in the paper's units. Positions are [SL, BL, WL] from the
# reference point F (top of the vehicle on its axis), body axes, WL growing downward.
# Table 1 holds the mass properties WITH the 6 g internal mass at d_IM = 6 cm,
# psi_IM = 180 deg (docs/CONVENTIONS.md section 1).
mass: {value: 91.1, unit: g, source: "Table 1", range: [88.0, 94.0], range_reason: "weighed (Table 1); +-3 % covers a kitchen scale and a battery or marker swap"}
cg_F: {value: [-0.33, 0.0, 20.0], unit: cm, source: "Table 1, SL/BL/WL F->CG", range: [[-1.33, 0.67], [-1.0, 1.0], [19.0, 21.0]], range_reason: "Table 1's bare-body mass centre +-1 cm each way: a rebuild's battery strapping, wiring and glue move it by millimetres (the internal mass itself moves it by several)"}
inertia_diag: {value: [4011.0, 4292.0, 1013.0], unit: g*cm^2, source: "Table 1, I_XX, I_YY, I_ZZ about the mass center"}
inertia_products: {value: [0.0, 70.0, 0.0], unit: g*cm^2, source: "Table 1, I_XY, I_XZ, I_YZ as matrix elements of [I] (docs/CONVENTIONS.md)"}
internal_mass: {value: 6.0, unit: g, source: "Section V and III.A: 6 g internal mass"}
internal_mass_d_ref: {value: 6.0, unit: cm, source: "Table 1 / section III.A: d_IM of the validation tests"}
internal_mass_psi_ref: {value: 180.0, unit: deg, source: "Section III.A: psi_IM of the validation tests"}
P_F: {value: [0.0, 0.0, 22.0], unit: cm, source: "Table 1, SL/BL/WL F->P"}
rotor_hub_F: {value: [0.0, 0.0, 12.7], unit: cm, source: "Table 1, SL/BL/WL F->R"}
cp_lateral_F: {value: [0.0, 0.0], unit: cm, source: "Table 1, SL/BL F->CP"}
cp_wl_powered: {value: 16.0, unit: cm, source: "Table 1, WL F->CP powered flight", range: [10.0, 22.0], range_reason: "Table 1; the centre of pressure anywhere between the cushion top and the rotor hub"}
cp_wl_unpowered: {value: 19.0, unit: cm, source: "Table 1, WL F->CP unpowered flight", range: [12.0, 25.0], range_reason: "Table 1; the centre of pressure anywhere between the cushion top and the rotor hub"}
cd_powered: {value: 1.0, unit: "-", source: "Table 1, C_D powered flight", range: [0.5, 1.5], range_reason: "Table 1 from the paper's fit; bluff bodies with a spinning rotor 0.5-1.5 (Hoerner, Fluid-Dynamic Drag, 1965)"}
cd_unpowered: {value: 0.6, unit: "-", source: "Table 1, C_D unpowered flight", range: [0.3, 1.2], range_reason: "Table 1 from the paper's fit; a stopped rotor over a cage 0.3-1.2 (Hoerner 1965)"}
damping_coeffs: {value: [-0.3, -0.3, -0.3], unit: "-", source: "Table 1, C_lp, C_mq, C_nr"}
ref_diameter: {value: 25.4, unit: cm, source: "Table 1, D"}
ref_area: {value: 506.7, unit: cm^2, source: "Table 1, S"}
rotor_lag_tau: {value: 0.17, unit: s, source: "Table 1, tau (section IV.B video of the tip-path plane)", range: [0.08, 0.35], range_reason: "read from a video of the tip-path plane (sec. IV.B): +-50 %"}
rotor_lag_inertial: {value: 0.0, unit: "-", source: "0: Eqs. 15-16 as printed, the filtered Euler angles lag the body's, so a turn about a tilted shaft tilts the rotor (the Euler roll and pitch of an axis that stays put change as the body yaws); 1: the filtered tip-path-plane axis stays put in inertial space while the body turns about it (Eqs. 15-16 plus the Euler kinematics of the yaw rate, dynamics.rotor_lag_rates); the paper's own flights barely turn, so the printed form is the default", range: [0.0, 1.0], range_reason: "a weight between the printed lag (0) and the inertial one (1)"}
rotor_radius: {value: 10.6, unit: cm, source: "Section III.A: blade radius 10.6 cm"}
height: {value: 25.4, unit: cm, source: "Section III.A: prototype height"}
