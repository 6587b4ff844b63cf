# Extended model fitted by `ngnrmm-map validate` on cmu_beta0.csv
# finding: slip_sinkage (slip)
# use: ngnrmm-map run CONFIG --model-config docs/validation-cmu-sandbox/beta0/extended_model.yaml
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
  - name: slip_sinkage
    parameters:
      n1_drive: 0.54878
      n1_brake: 0.997393
  - name: bulldozing
    parameters:
      a: 1.43023
  pass_number: 1
  track_model: uniform_pressure
