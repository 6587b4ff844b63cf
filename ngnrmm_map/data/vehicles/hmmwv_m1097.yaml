# HMMWV-class 4x4 (heavy variant). Dimensions and powertrain after public specifications of the
# M1097A2 / M998 family (37x12.50R16.5 tires, 6.5 L diesel ~160 hp, 4,672 kg GVW, 0.41 m
# clearance); deflection, lug fraction, design slip and vehicle resistance are representative.
name: hmmwv_m1097
description: HMMWV-class 4x4 at gross vehicle weight, all wheels driven
provenance:
  status: representative
  sources:
    - "public HMMWV M1097A2 specifications: GVW 4,672 kg, 37x12.50R16.5 tires (radius 0.47 m, section width 0.32 m), 160 hp (119 kW), ground clearance 0.41 m, top speed 113 km/h, wheelbase 3.30 m"
  notes: "tire deflection, lug fraction, drivetrain efficiency and vehicle resistance are representative"
mass_kg: 4672
n_axles: 2
wheelbase_m: 3.30
wheel:
  radius_m: 0.47
  width_m: 0.32
  tire_deflection_m: 0.03
  lug_fraction: 0.4
  section_height_m: 0.24
ground_clearance_m: 0.41
powertrain:
  engine_power_kW: 119
  drivetrain_efficiency: 0.75
max_speed_kph: 105
min_speed_kph: 2.0
design_slip: 0.2
vehicle_resistance_coef: 0.025
firm_surface:
  traction_coef: 0.75
  slip_ref: 0.05
# Legacy NRMM cone-index model inputs (mobility index). Tire 37x12.50R16.5: section width 12.5 in,
# outside diameter 37 in, section height (37 - 16.5)/2 = 10.25 in; deflection ratio from the
# deflection above (0.03 m / 0.26 m); automatic transmission; hp per ton from the powertrain.
cone_index:
  tracked: false
  tire_section_width_m: 0.3175
  tire_diameter_m: 0.94
  tire_section_height_m: 0.26
  deflection_ratio: 0.115
  chains: false
  transmission: automatic
