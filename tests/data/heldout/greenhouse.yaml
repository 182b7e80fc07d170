# Held-out: not an FPD controller (no roles, no control period), new MFs and operators.
fuzzygen: 1
name: greenhouse
controllers:
  vent:
    description: roof vent opening from temperature and humidity
    operators: {and: prod, or: probor}
    inputs:
      temp:
        unit: degC
        scale: 1.0
        universe: {min: 0.0, max: 40.0, points: 161}
        terms:
          cold: {mf: zmf, params: [5.0, 18.0]}
          mild: {mf: gbellmf, params: [6.0, 2.0, 21.0]}
          hot: {mf: sigmf, params: [28.0, 0.6]}
      hum:
        unit: "%"
        scale: 1.0
        universe: {min: 0.0, max: 100.0, points: 101}
        terms:
          dry: {mf: trapmf, params: [0.0, 0.0, 30.0, 50.0]}
          ok: {mf: gauss2mf, params: [50.0, 8.0, 60.0, 8.0]}
          wet: {mf: smf, params: [65.0, 90.0]}
    outputs:
      opening:
        unit: "%"
        scale: 1.0
        defuzzify: bisector
        default: 10.0
        universe: {min: 0.0, max: 100.0, points: 201}
        terms:
          shut: {mf: zmf, params: [0.0, 20.0]}
          half: {mf: gauss2mf, params: [40.0, 10.0, 60.0, 10.0]}
          wide: {mf: sigmf, params: [80.0, 0.3]}
    rules:
      list:
        - {if: {temp: cold}, then: {opening: shut}}
        - {if: {temp: mild, hum: dry}, then: {opening: shut}}
        - {if: {temp: mild, hum: ok}, then: {opening: half}}
        - {if: {temp: hot}, connective: or, then: {opening: wide}}
        - {if: {temp: mild, hum: wet}, connective: or, then: {opening: half}, weight: 0.6}
        - {if: {temp: hot, hum: wet}, then: {opening: wide}}
    table: {points: [33, 33], dtype: [float32]}
