# Held-out for the N-input bounds and breakpoint-aligned axes: four inputs, chosen before the
# code that sizes and bounds them and never tuned on. trapmf / gaussmf / gbellmf / trimf inputs,
# AND min, centroid, rule weights.
fuzzygen: 1
name: kiln
controllers:
  burner:
    inputs:
      temp:
        scale: 1.0
        universe: {min: 200.0, max: 1200.0, points: 201}
        terms:
          low: {mf: trapmf, params: [200.0, 200.0, 450.0, 700.0]}
          mid: {mf: trimf, params: [500.0, 750.0, 1000.0]}
          high: {mf: trapmf, params: [850.0, 1050.0, 1200.0, 1200.0]}
      rise:
        scale: 1.0
        universe: {min: -50.0, max: 150.0, points: 201}
        terms:
          falling: {mf: gaussmf, params: [-50.0, 25.0]}
          steady: {mf: gaussmf, params: [40.0, 30.0]}
          fast: {mf: gbellmf, params: [40.0, 3.0, 150.0]}
      draft:
        scale: 1.0
        universe: {min: 0.0, max: 1.0, points: 101}
        terms:
          closed: {mf: trimf, params: [0.0, 0.0, 0.6]}
          open: {mf: trimf, params: [0.25, 1.0, 1.0]}
      oxygen:
        scale: 1.0
        universe: {min: 0.0, max: 21.0, points: 211}
        terms:
          lean: {mf: trapmf, params: [0.0, 0.0, 2.0, 6.0]}
          rich: {mf: trapmf, params: [3.0, 9.0, 21.0, 21.0]}
    outputs:
      gas:
        scale: 1.0
        universe: {min: 0.0, max: 100.0, points: 201}
        terms:
          trickle: {mf: trimf, params: [0.0, 0.0, 30.0]}
          some: {mf: trimf, params: [15.0, 45.0, 75.0]}
          much: {mf: trapmf, params: [55.0, 85.0, 100.0, 100.0]}
    rules:
      list:
        - {if: {temp: low, rise: falling}, then: {gas: much}}
        - {if: {temp: low, rise: steady}, then: {gas: much}, weight: 0.8}
        - {if: {temp: low, rise: fast}, then: {gas: some}}
        - {if: {temp: mid, rise: steady}, then: {gas: some}}
        - {if: {temp: mid, rise: fast}, then: {gas: trickle}}
        - {if: {temp: mid, rise: falling}, then: {gas: much}, weight: 0.6}
        - {if: {temp: high}, then: {gas: trickle}}
        - {if: {draft: open, oxygen: rich}, then: {gas: some}, weight: 0.5}
        - {if: {draft: closed, oxygen: lean}, then: {gas: trickle}}
