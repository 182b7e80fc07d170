# Held-out: one input.
fuzzygen: 1
name: blender
controllers:
  speed:
    inputs:
      thickness:
        scale: 1.0
        universe: {min: 0.0, max: 10.0, points: 201}
        terms:
          thin: {mf: dsigmf, params: [-5.0, 3.0, 3.0, 3.0]}
          medium: {mf: psigmf, params: [3.0, 2.0, 7.0, -2.0]}
          thick: {mf: sigmf, params: [7.0, 2.0]}
    outputs:
      rpm:
        scale: 1.0
        defuzzify: mom
        universe: {min: 0.0, max: 1.0, points: 101}
        terms:
          slow: {mf: trimf, params: [0.0, 0.0, 0.5]}
          fast: {mf: trimf, params: [0.3, 1.0, 1.0]}
    rules:
      list:
        - {if: {thickness: thin}, then: {rpm: fast}}
        - {if: {thickness: medium}, then: {rpm: slow}, weight: 0.7}
        - {if: {thickness: thick}, then: {rpm: slow}}
