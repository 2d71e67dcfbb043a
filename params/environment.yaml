# The flight facility.
gravity: {value: 9.81, unit: m/s^2, source: "standard"}
air_density: {value: 1.2, unit: kg/m^3, source: "Project choice: indoor air at ~300 m elevation (Atlanta), the paper gives none"}
