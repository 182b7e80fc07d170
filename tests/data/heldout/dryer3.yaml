# Held-out: three inputs.
fuzzygen: 1
name: dryer
controllers:
  heat:
    inputs:
      moisture:
        scale: 1.0
        universe: {min: 0.0, max: 1.0, points: 101}
        terms:
          low: {mf: zmf, params: [0.1, 0.5]}
          high: {mf: smf, params: [0.3, 0.9]}
      load:
        scale: 1.0
        universe: {min: 0.0, max: 10.0, points: 101}
        terms:
          small: {mf: trimf, params: [0.0, 0.0, 6.0]}
          big: {mf: pimf, params: [3.0, 7.0, 10.0, 12.0]}
      temp:
        scale: 1.0
        universe: {min: 20.0, max: 80.0, points: 121}
        terms:
          cool: {mf: trapmf, params: [20.0, 20.0, 35.0, 55.0]}
          warm: {mf: trimf, params: [40.0, 80.0, 80.0]}
    outputs:
      power:
        scale: 1.0
        defuzzify: som
        universe: {min: 0.0, max: 1.0, points: 101}
        terms:
          off: {mf: trimf, params: [0.0, 0.0, 0.4]}
          mid: {mf: trimf, params: [0.2, 0.5, 0.8]}
          full: {mf: trimf, params: [0.6, 1.0, 1.0]}
    rules:
      list:
        - {if: {moisture: low}, then: {power: off}}
        - {if: {moisture: high, temp: cool}, then: {power: full}}
        - {if: {moisture: high, temp: warm}, then: {power: mid}}
        - {if: {load: big, moisture: high}, then: {power: full}, weight: 0.8}
        - {if: {load: small, temp: warm}, then: {power: off}, weight: 0.5}
