# Held-out for the N-input bounds and breakpoint-aligned axes: three inputs, chosen before the
# code that sizes and bounds them and never tuned on. gauss2mf / trapmf / trimf inputs,
# AND prod, OR max, centroid.
fuzzygen: 1
name: still
controllers:
  reflux:
    operators: {and: prod, or: max}
    inputs:
      head:
        scale: 1.0
        universe: {min: 70.0, max: 100.0, points: 151}
        terms:
          cool: {mf: trapmf, params: [70.0, 70.0, 76.0, 80.0]}
          ok: {mf: gauss2mf, params: [78.0, 1.5, 82.0, 2.0]}
          hot: {mf: trapmf, params: [83.0, 90.0, 100.0, 100.0]}
      abv:
        scale: 1.0
        universe: {min: 0.0, max: 100.0, points: 101}
        terms:
          weak: {mf: trimf, params: [0.0, 0.0, 70.0]}
          strong: {mf: trimf, params: [50.0, 100.0, 100.0]}
      flow:
        scale: 1.0
        universe: {min: 0.0, max: 5.0, points: 101}
        terms:
          slow: {mf: trapmf, params: [0.0, 0.0, 1.0, 3.0]}
          fast: {mf: trapmf, params: [2.0, 4.0, 5.0, 5.0]}
    outputs:
      ratio:
        scale: 1.0
        universe: {min: 0.0, max: 10.0, points: 201}
        terms:
          low: {mf: trimf, params: [0.0, 0.0, 4.0]}
          mid: {mf: trimf, params: [2.0, 5.0, 8.0]}
          high: {mf: trimf, params: [6.0, 10.0, 10.0]}
    rules:
      list:
        - {if: {head: cool}, then: {ratio: low}}
        - {if: {head: ok, abv: weak}, then: {ratio: high}}
        - {if: {head: ok, abv: strong}, then: {ratio: mid}}
        - {if: {head: hot}, then: {ratio: high}}
        - {if: {flow: fast, abv: weak}, then: {ratio: high}, weight: 0.7}
        - {if: {flow: slow, abv: strong}, then: {ratio: low}, weight: 0.5}
