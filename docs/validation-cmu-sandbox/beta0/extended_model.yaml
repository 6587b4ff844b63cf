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
      n1_drive: 0.5464996694259038
      n1_brake: 1.0275975845379843
  - name: bulldozing
    parameters:
      a: 1.2903866945486866
  - name: empirical
    quantity: drawbar_pull_N
    covariate: load_N
    relative_eps: null
    x_mean: 23.605315555555553
    x_scale: 1.970031291880135
    knots:
    - -0.4561435441454036
    - 0.32244992608122425
    - 0.7213572953393024
    coefficients:
    - 3.3352637434356422
    - 3.623817346561452
    - -2.7809442222572733
    - 1.414812106791995
    - -0.7935128191433071
  pass_number: 1
