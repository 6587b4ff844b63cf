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
  - name: slip_sinkage
    parameters:
      n1_drive: 0.6157886623762208
      n1_brake: 1.1094958733388693
  - name: bulldozing
    parameters:
      a: 1.2260084460742702
  - name: empirical
    quantity: drawbar_pull_N
    covariate: load_N
    relative_eps: null
    x_mean: 22.3763444537037
    x_scale: 2.1081944044787004
    knots:
    - -0.4989779175340428
    - 0.11946243940372049
    - 0.7078953644530344
    coefficients:
    - 2.802542156972597
    - 3.7922799948932506
    - -3.264857967910566
    - 1.0942169919708027
    - 0.7732684817031191
  pass_number: 1
