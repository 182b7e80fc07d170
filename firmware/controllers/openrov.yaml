# fuzzygen controller file: the collision-avoidance controller of an OpenROV 2.x mini-ROV,
# after "Autonomous control of the underwater remotely operated vehicle in collision situation
# with stationary obstacle" (the paper): distance (Table 1) and orientation (Table 2) FPD
# controllers with Table 3 scaling, plus a depth controller the paper does not give.
#
# Conventions (README "Conventions"; one convention from YAML to PWM):
#   * every input and output lives on the normalised universe [-1, 1]; physical = scale * normalised;
#   * e is an error, de its rate over the control period: de_k = (e_k - e_(k-1)) / control_period_s;
#   * positive thrust = forward (horizontal) or down (vertical); pulse > neutral for positive thrust;
#   * rule tables read like the paper's: rows are de, columns are e; a cell "RM/LM" lists one term
#     per output, in the order of `outputs` under `table`.
#
# Membership functions: the paper shows them only as figures (Figs. 8-9) that are not in the text.
# They are reconstructed as evenly spaced triangles on [-1, 1] (peaks at the term positions,
# neighbouring triangles crossing at 0.5; the outer ones are half-triangles up to the edge), the
# common default of the scikit-fuzzy tooling the paper used, with exceptions found in
# closed-loop simulation (docs/simulation.md): the distance error e_d has a narrow Z (from
# -0.45 m to +1.2 m) with N and P shoulders beyond, the distance output's NM spans +-0.5, and
# the orientation scaling is k_e = 90 deg, k_de = 180 deg/s instead of Table 3's 180 and 30.
# With plain triangles the surface is flat near e_d = 0 (T_N1 grows as e^2), the thrust stays
# inside the ESC's zero band within ~15 cm of d_ref, and the vehicle drifts into the wall.
fuzzygen: 1
name: openrov
description: OpenROV 2.x collision avoidance (distance, orientation) and depth hold
control_period_s: 0.2          # the paper controls at f = 5 Hz

controllers:
  distance:
    description: >-
      Distance to the wall (Table 1). e_d = d_hat - d_ref is positive when the wall is farther
      than d_ref (go forward); its rate de_d is negative while closing in.
    inputs:
      e_d:
        role: error
        description: e_d = d_hat - d_ref
        unit: m
        scale: 2.4             # k_e, Table 3
        universe: {min: -1.0, max: 1.0, points: 257}   # steps of 1/128: -0.1875 is a sample
        # Z rises from -0.45 m and falls to +1.2 m, N and P are shoulders beyond (see the
        # header): e_d >= -d_ref = -0.5 m (-0.21 normalised), so N is fitted to the reachable
        # side: it reaches 1 at 5 cm from the wall (on a grid line of the 65-point table).
        terms:
          N: {mf: trapmf, params: [-1.0, -1.0, -0.1875, 0.0]}
          Z: {mf: trimf, params: [-0.1875, 0.0, 0.5]}
          P: {mf: trapmf, params: [0.0, 0.5, 1.0, 1.0]}
      de_d:
        role: rate
        description: de_d = (e_d[k] - e_d[k-1]) / T
        unit: m/s
        scale: 0.6             # k_de, Table 3 (0.6 m per second)
        universe: {min: -1.0, max: 1.0, points: 201}
        terms:
          N: {mf: trimf, params: [-1.0, -1.0, 0.0]}
          Z: {mf: trimf, params: [-1.0, 0.0, 1.0]}
          P: {mf: trimf, params: [0.0, 1.0, 1.0]}
    outputs:
      T_N1:
        description: surge thrust, the same on both horizontal thrusters (R reverse, NM no motion, F forward)
        unit: "1"              # fraction of full thrust
        scale: 0.5             # k_tau, Table 3 (-0.50 to 0.50)
        thrusters: [right, left]
        defuzzify: centroid
        universe: {min: -1.0, max: 1.0, points: 201}
        terms:
          R: {mf: trimf, params: [-1.0, -1.0, 0.0]}
          NM: {mf: trimf, params: [-0.5, 0.0, 0.5]}   # narrow: see the header
          F: {mf: trimf, params: [0.0, 1.0, 1.0]}
    rules:
      table:                   # Table 1: rows de_d, columns e_d
        rows: de_d
        columns: e_d
        cells:
          #    N    Z    P
          N: [R,   R,   NM]
          Z: [R,   NM,  F]
          P: [NM,  F,   F]
    # table scheme "mesh": a crease-aligned triangle mesh sized so that its error bound over the
    # whole domain is within 1 us of ESC pulse (README "Table schemes"); points: the grid of the
    # uniform table kept for comparison (fuzzygen report)
    table: {points: [65, 65], dtype: [float32, q15], scheme: mesh, tolerance: {us: 1.0}, budget_bytes: 16384}

  orientation:
    description: >-
      Orientation to the wall (Table 2). e_psi = psi_ref - psi_hat with psi_ref = 90 deg
      (perpendicular); e_psi > 0 (psi_hat < 90 deg) asks for a left turn (RM forward, LM reverse).
    inputs:
      e_psi:
        role: error
        description: e_psi = psi_ref - psi_hat
        unit: deg
        scale: 90.0            # Table 3: 180; psi_hat lies in (0, 180) deg: |e_psi| < 90 deg at psi_ref = 90
        universe: {min: -1.0, max: 1.0, points: 201}
        terms:
          VN: {mf: trimf, params: [-1.0, -1.0, -0.5]}
          N: {mf: trimf, params: [-1.0, -0.5, 0.0]}
          Z: {mf: trimf, params: [-0.5, 0.0, 0.5]}
          P: {mf: trimf, params: [0.0, 0.5, 1.0]}
          VP: {mf: trimf, params: [0.5, 1.0, 1.0]}
      de_psi:
        role: rate
        description: de_psi = (e_psi[k] - e_psi[k-1]) / T
        unit: deg/s
        scale: 180.0           # Table 3: 30 deg/s, which limit-cycles at 5 Hz (README Deviations 12)
        universe: {min: -1.0, max: 1.0, points: 201}
        terms:
          VN: {mf: trimf, params: [-1.0, -1.0, -0.5]}
          N: {mf: trimf, params: [-1.0, -0.5, 0.0]}
          Z: {mf: trimf, params: [-0.5, 0.0, 0.5]}
          P: {mf: trimf, params: [0.0, 0.5, 1.0]}
          VP: {mf: trimf, params: [0.5, 1.0, 1.0]}
    outputs:
      T_N2_RM:
        description: yaw thrust share of the right thruster RM
        unit: "1"
        scale: 0.5             # k_tau, Table 3
        thrusters: [right]
        defuzzify: centroid
        universe: {min: -1.0, max: 1.0, points: 201}
        terms:
          R: {mf: trimf, params: [-1.0, -1.0, -0.5]}
          SR: {mf: trimf, params: [-1.0, -0.5, 0.0]}
          NM: {mf: trimf, params: [-0.5, 0.0, 0.5]}
          SF: {mf: trimf, params: [0.0, 0.5, 1.0]}
          F: {mf: trimf, params: [0.5, 1.0, 1.0]}
      T_N2_LM:
        description: yaw thrust share of the left thruster LM
        unit: "1"
        scale: 0.5
        thrusters: [left]
        defuzzify: centroid
        universe: {min: -1.0, max: 1.0, points: 201}
        terms:
          R: {mf: trimf, params: [-1.0, -1.0, -0.5]}
          SR: {mf: trimf, params: [-1.0, -0.5, 0.0]}
          NM: {mf: trimf, params: [-0.5, 0.0, 0.5]}
          SF: {mf: trimf, params: [0.0, 0.5, 1.0]}
          F: {mf: trimf, params: [0.5, 1.0, 1.0]}
    rules:
      table:                   # Table 2: rows de_psi, columns e_psi, cells RM/LM
        rows: de_psi
        columns: e_psi
        outputs: [T_N2_RM, T_N2_LM]
        cells:
          #     VN      N      Z      P      VP
          VN: [R/F,   R/F,   SR/SF, SR/SF, NM/NM]
          # N/Z and N/VP: the paper prints SF/SF and SR/SR, the only cells where both thrusters
          # get the same non-zero command; their mirror cells P/Z = SF/SR and P/VN = SR/SF say
          # SR/SF and SF/SR. As printed, SF/SF drives the vehicle forward into the wall while it
          # yaws (fuzzygen lint: FZL006; docs/simulation.md: Fig. 14 collides).
          N:  [R/F,   SR/SF, SR/SF, NM/NM, SF/SR]
          # Z/VP: the paper prints SR/SR; its text (e_psi VP, de_psi Z -> left turn, RM SF and
          # LM SR) and the mirror cell Z/VN = SR/SF say SF/SR. README: Deviations from the paper.
          Z:  [SR/SF, SR/SF, NM/NM, SF/SR, SF/SR]
          P:  [SR/SF, NM/NM, SF/SR, SF/SR, F/R]
          VP: [NM/NM, SF/SR, SF/SR, F/R,   F/R]
    table: {points: [65, 65], dtype: [float32, q15], scheme: mesh, tolerance: {us: 1.0}, budget_bytes: 16384}

  depth:
    description: >-
      Depth hold. NOT FROM THE PAPER: the paper treats depth as a separate loop and gives only
      its Table 3 scaling; this is a conventional 5x5 PD rule base (output index = e index +
      de index, saturated). e_z = z_ref - z is positive when the vehicle is above its target
      depth (z is depth, positive down); positive T_z pushes the vehicle down.
    inputs:
      e_z:
        role: error
        description: e_z = depth_ref - depth
        unit: m
        scale: 5.0             # k_e, Table 3
        universe: {min: -1.0, max: 1.0, points: 201}
        terms:
          NB: {mf: trimf, params: [-1.0, -1.0, -0.5]}
          NS: {mf: trimf, params: [-1.0, -0.5, 0.0]}
          Z: {mf: trimf, params: [-0.5, 0.0, 0.5]}
          PS: {mf: trimf, params: [0.0, 0.5, 1.0]}
          PB: {mf: trimf, params: [0.5, 1.0, 1.0]}
      de_z:
        role: rate
        description: de_z = (e_z[k] - e_z[k-1]) / T
        unit: m/s
        scale: 1.25            # k_de, Table 3
        universe: {min: -1.0, max: 1.0, points: 201}
        terms:
          NB: {mf: trimf, params: [-1.0, -1.0, -0.5]}
          NS: {mf: trimf, params: [-1.0, -0.5, 0.0]}
          Z: {mf: trimf, params: [-0.5, 0.0, 0.5]}
          PS: {mf: trimf, params: [0.0, 0.5, 1.0]}
          PB: {mf: trimf, params: [0.5, 1.0, 1.0]}
    outputs:
      T_z:
        description: vertical thrust, positive down
        unit: "1"
        scale: 1.0             # k_tau, Table 3 (-1.00 to 1.00)
        thrusters: [vertical]
        defuzzify: centroid
        universe: {min: -1.0, max: 1.0, points: 201}
        terms:
          NB: {mf: trimf, params: [-1.0, -1.0, -0.5]}
          NS: {mf: trimf, params: [-1.0, -0.5, 0.0]}
          Z: {mf: trimf, params: [-0.5, 0.0, 0.5]}
          PS: {mf: trimf, params: [0.0, 0.5, 1.0]}
          PB: {mf: trimf, params: [0.5, 1.0, 1.0]}
    rules:
      table:                   # rows de_z, columns e_z; cell = sat(i_e + i_de)
        rows: de_z
        columns: e_z
        cells:
          #     NB  NS  Z   PS  PB
          NB: [NB, NB, NB, NS, Z ]
          NS: [NB, NB, NS, Z,  PS]
          Z:  [NB, NS, Z,  PS, PB]
          PS: [NS, Z,  PS, PB, PB]
          PB: [Z,  PS, PB, PB, PB]
    # 3 us, not 1: with k_tau = 1 a us is half what it is for the horizontal outputs, and the
    # sizer's error falls only as h^2 here (4.6 us at 57 x 57 nodes, 2.8 at 73 x 73, 1.8 at
    # 97 x 97, 1.3 at 113 x 113 = 27.9 KB): 1 us needs about 130 x 130 nodes (~36 KB), over the
    # 16 KB budget; 3 us takes 73 x 73 nodes (12.1 KB), and the ATmega2560 image stays within
    # 40 KB (README "Measured", "Not met yet"). Other widths per interval do not help: the error is spread
    # over every interval, and free widths per strip still need ~101 x 101 nodes, ~22.6 KB
    # (docs/tables.md "The depth surface at 1 us")
    table: {points: [65, 65], dtype: [float32, q15], scheme: mesh, tolerance: {us: 3.0}, budget_bytes: 16384}

vehicle:
  controllers: {distance: distance, orientation: orientation, depth: depth}
  # Vertical thrust that holds the vehicle's net buoyancy, added to the depth controller's
  # output while depth is valid, so the PD needs no steady depth error for it. Measure it by
  # hovering (the T_z the depth loop settles to) or from (B - W) / full thrust: 0.112 for the
  # simulated OpenROV (0.435 N positively buoyant, 3.88 N per thruster; docs/simulation.md).
  vertical_trim: 0.112
  pwm:                         # OpenROV 2.x ESCs on the ATmega2560, 50 Hz servo frame
    min_us: 1000
    max_us: 2000
    neutral_us: 1500
    deadband_us: 50            # the ESCs ignore +-50 us around neutral: commands jump over it
    forward_modifier: 1.0
    reverse_modifier: 2.0      # the props give about half the thrust in reverse
    zero_band: 0.001           # |thrust| below this gives exactly neutral
  supervisor:                  # Fig. 10
    detect_range_m: 1.0        # the LVS detected the wall below 1 m in the paper's tests
    d_ref_m: 0.5
    psi_ref_deg: 90.0
    cruise_thrust: 0.3         # forward thrust while no obstacle is in range
    hold_steps: 10             # LVS dropouts tolerated (holding still) before cruising again
    # Brake for the speed seen: a frame beyond detect_range right after a far sighting enters AVOID
    # when d_hat - d_ref <= s + s^2 / (2 a T^2) + 0.5 m (s: the closing step seen per period).
    # a = the distance FPD's full reverse on the simulated OpenROV: T_N1 = -0.833 k_tau = -0.417 on
    # both thrusters (reverse_modifier 2 undoes the props' half thrust in reverse, so -0.417 is
    # 0.417 x 3.88 N each), 3.23 N on 2.5 kg + 1.26 kg added mass (X_udot), drag neglected
    # (it only helps): 0.86 m/s^2 (README Deviations 19).
    brake_decel_mps2: 0.86

# Design properties `fuzzygen lint` checks on this file (as if given with --antisymmetric /
# --point-symmetric): a failing one is a warning (FZL012-FZL015), so `fuzzygen lint --strict`
# (CI, .ci/run) fails; a holding one is reported as FZL017 with its deviation. Not hashed: it
# changes no generated byte.
lint:
  antisymmetric: [orientation.T_N2_RM=-T_N2_LM]   # a pure rotation: the AVR step reads one table
  point_symmetric: [orientation.T_N2_RM, orientation.T_N2_LM, depth.T_z]
