# Extended model fitted by `ngnrmm-map validate` on cmu_beta45.csv
# finding: slip_sinkage (slip)
# use: ngnrmm-map run CONFIG --model-config docs/validation-cmu-sandbox/beta0_45/extended_model.yaml
model:
  name: simple_terramechanics
  pressure_sinkage: bekker
  second_layer: true
  frozen_below_c: -1.0
  non_soil:
    water: nogo
    rock_paved: firm
    urban: firm
  extensions:
  - name: calibration
    parameters:
      k_multiplier: 0.378854
      shear_multiplier: 1.85488
  - name: slip_sinkage
    parameters:
      n1_drive: 0.23418
      n1_brake: 0.704826
  pass_number: 1
  track_model: uniform_pressure
