# Default configuration of the laser vision tool (lvs).
#
# Any file passed with --config is merged over this one (only the keys it
# sets change); a calibration file written by `lvs calibrate` and passed with
# --calib is merged last.  Units: metres, pixels, degrees, 8-bit digital
# numbers (DN).
#
# Frames: body frame of the vehicle (Fossen): x forward, y starboard, z down.
# The camera's optical centre is the origin and its optical axis is body x;
# image u grows to starboard, image v grows downwards.

camera:
  # Sensor size the intrinsics below refer to.
  width: 1920
  height: 1080
  # Focal lengths in pixels.  Source: an OpenROV front camera calibrated in
  # water gave fx ~ 630 px at 1280x720; scaled by 1920/1280 = 1.5 this is
  # ~945 px at 1920x1080.  Square pixels assumed (fy = fx).
  fx: 945.0
  fy: 945.0
  # Principal point; pixel centres are at integer coordinates, so the image
  # centre of a 1920x1080 frame is (959.5, 539.5).
  cx: 959.5
  cy: 539.5

lasers:
  # Two lasers parallel to the optical axis, offsets from the optical centre
  # in the body frame (y starboard, z down), metres.
  # Spacing: no public figure for OpenROV's laser spacing was found;
  # commercial ROV scaling lasers are 50 mm apart, hence +/-25 mm.
  # Height: the lasers sit below the camera (their dots fall in image
  # quadrants III and IV); 30 mm is an assumption -- measure your vehicle
  # or run `lvs calibrate`.
  right: {y: 0.025, z: 0.030}   # L1, starboard laser
  left: {y: -0.025, z: 0.030}   # L2, port laser
  # Laser colour: red, green or blue.  Selects the default RGB thresholds
  # and the channel whose intensity weights the centroids.
  colour: red

detection:
  # Gaussian blur kernel (odd, pixels) applied before thresholding.
  blur_ksize: 5
  # Per-channel thresholds [R, G, B] on the blurred image (cv2.inRange);
  # null = derived from the laser colour (laser channel >= 40, others free).
  rgb_lower: null
  rgb_upper: null
  # Colour dominance: laser channel - dominance_gain * (brighter other
  # channel) must reach min_dominance DN.  Rejects the blue-green water and
  # wall; a gain below 1 keeps a faint dot on a bright patch of wall.
  min_dominance: 25
  dominance_gain: 0.5
  # SimpleBlobDetector filters.
  min_area_px: 1
  max_area_px: 40000
  min_inertia_ratio: 0.05
  # More candidate blobs than this in one frame -> status ambiguous.
  max_blobs: 32
  # A dot must lie within this distance (px) of its laser's image line
  # (the line from the principal point along the laser offset).
  epipolar_tol_px: 6.0
  # Rows above the principal point kept in the quadrant III/IV mask.
  mask_margin_px: 2
  # Frame is "dark" when its mean is below this and no blob is found.
  dark_mean_dn: 6.0
  # Frame is "saturated" when more than this fraction of the lower half has
  # a channel at 255.
  saturated_fraction: 0.25
  # Half-size of the centroid window, in multiples of the blob radius.
  centroid_window: 2.5
  # Fine centroid (lvs.detect.fine_centroid): Gaussian-windowed centroids
  # of the luma (JPEG keeps it at full resolution, unlike the subsampled
  # chroma the laser channel depends on) and of the laser channel (less
  # ambient wall texture), combined by inverse variance.  false = the coarse
  # laser-channel moments only.
  fine_centroid: true
  # Remove the shift that the wall's albedo gradient under the dot gives
  # its centroid (gradient measured on the ambient-lit wall around the dot;
  # assumes the wall's texture is the same in the laser's colour).
  albedo_correction: true
  # Optical blur of the camera (Gaussian sigma, px): the part of the dot's
  # width that the albedo gradient does not shift.  Measure it on a point
  # source (or fit it from dots at several ranges); 0.8 px is typical of a
  # small camera at 1920x1080 (and the renderer's default).
  psf_sigma_px: 0.8
  # Two plausible pairs whose distance differs by more than this fraction,
  # or psi by more than ambiguous_psi_deg, and whose scores are within
  # ambiguous_score_margin -> status ambiguous.
  ambiguous_d_fraction: 0.03
  ambiguous_psi_deg: 5.0
  ambiguous_score_margin: 4.0
  # Candidate search.  "line" (default): along each laser's image line,
  # peaks of the laser channel scored by their contrast against the wall
  # beside them, their colour relative to that background and their size
  # for the range they imply (lvs.detect.LineSearch, docs/lvs.md).
  # "paper": the paper's front end (quadrants III/IV, blur, RGB thresholds
  # and colour dominance, SimpleBlobDetector) with the settings above.
  front_end: line
  # Half-width (px) of the band searched across each laser's line: the
  # dot's distance from the line (epipolar_tol_px) plus the calibration's
  # uncertainty.
  line_band_px: 6.0
  # Window (px along the line) over which a peak's prominence is measured.
  line_wlen_px: 101
  # Most peaks tested per laser line (the most prominent first), and most
  # candidates kept per line (the search stops there: the wall's dot and a
  # bubble or two in the beam).
  max_line_peaks: 6
  max_line_dots: 3
  # Only candidates at least crowd_fraction as prominent as the line's
  # most prominent peak count towards max_line_dots (faint peaks of the
  # wall's texture do not make a line crowded; they stay candidates).
  crowd_fraction: 0.25
  # A peak must rise this far above the wall beside it (DN of the laser
  # channel) and min_snr times the strip's pixel-to-pixel noise.
  min_contrast_dn: 12.0
  min_snr: 6.0
  # Colour of a peak's excess over its background (summed over a disc of
  # at least 8 px radius: JPEG keeps only the block average of a small
  # dot's chroma).  The laser channel must be lifted, relative to its
  # background, min_lift_ratio times more than the others, and
  # white_lift_margin times more than a white excess (a lamp's highlight)
  # would lift it; or else the other channels must be at most
  # max_cross_ratio of the laser channel's excess and cross_margin times
  # what the wall's own colour (its texture) gives.  For a dot whose laser
  # channel is clipped the test uses the unclipped pixels beside the white
  # core (JPEG spreads its lack of colour over them) and
  # max_cross_ratio_clipped.  A blue laser on a yellow wall looks green
  # (its green leak reflects more than its blue): the lift test keeps it.
  max_cross_ratio: 0.85
  max_cross_ratio_clipped: 0.85
  min_lift_ratio: 1.3
  white_lift_margin: 1.5
  cross_margin: 0.6
  # Expected beam on the wall: FWHM at the laser (mm) and its growth
  # (mrad); a peak's width along the line must be within size_tolerance of
  # the image of that beam at the peak's range (more for a clipped core).
  beam_fwhm_mm: 2.0
  beam_divergence_mrad: 1.0
  size_tolerance: 2.5
  # Pair checks (docs/lvs.md, "Pair checks"): a frame is ok only when its
  # two dots look like the images of two identical beams on one wall.  A
  # lit bubble in a beam just before the wall overlaps the dot and moves it
  # outwards along its line.  Refused (ambiguous) when a dot's profile is
  # skewed outwards along its line by more than max_outward_skew_px (the
  # centroid in a window of two dot widths less the one in one width), is
  # asymmetric in any direction by more than max_asymmetry_px, or when the
  # fitted widths of the two dots differ by more than max_width_ratio.
  # A smaller outward skew raises the dot's sigma (uncertainty.skew_scale).
  max_outward_skew_px: 0.25
  max_asymmetry_px: 0.3
  max_width_ratio: 2.0
  # A beam stops at the wall: a dot with another laser-like spot farther
  # along its line (at least a quarter of its flux) is a lit bubble or a
  # particle, not the wall's dot; such pairs are not eligible (false: only
  # penalised, as before).
  beam_stops_at_wall: true
  # Twin rescue (docs/lvs.md, "Twins"): JPEG smears the white of a clipped
  # core over the rim whose colour the test reads, so a bright dot of a
  # green laser on a green or yellow wall can fail the colour test.  When
  # only one laser's dot is found, the other line's most prominent peak
  # that passed every other test is taken as its twin if it lifts the laser
  # channel at least twin_white_margin times more than a white excess
  # would, is within twin_prominence_ratio of the found dot's prominence,
  # and the pair then passes every pair check and limit; otherwise the
  # frame stays one_dot.
  twin_rescue: true
  twin_white_margin: 3.0
  twin_prominence_ratio: 2.0
  # When the line's strongest peak is no twin, any other peak of that line
  # that only the colour test refused is one if it lifts the laser channel
  # at least twin_window_margin times more than a white excess would (white
  # gives 1: lights and highlights on the tuning frames 0.92-1.02, the
  # walls' dots whose colour JPEG washed out 1.2-3.4), lies at a range one
  # wall within the psi limits allows, and passes the same prominence test
  # and every pair check.  0 = off.
  twin_window_margin: 1.2
  # The beam stops at the wall, also for the peaks only the colour test
  # refused (a wall's dot whose colour JPEG washed out): a chosen dot with
  # such a peak farther along its line (lifting the laser channel at least
  # twin_window_margin times what white would, and at least
  # beyond_reserve_fraction of the dot's prominence) may be a lit bubble
  # in front of the wall's dot, and the frame is ambiguous.  On the tuning
  # frames (seeds 0-7) the strongest such peak behind an ok frame's dot had
  # 0.24 of its prominence.  0 = off.
  beyond_reserve_fraction: 0.25
  # Two such peaks whatever their colour lift, one farther along each beam
  # than its chosen dot (each at least beyond_reserve_fraction of that dot's
  # prominence), whose ranges fit one wall at an angle inside the limits:
  # the wall's two dots with their colour washed out (a clipped core turns
  # white), the chosen pair lit bubbles before it, and the frame is
  # ambiguous.  On tuning seeds 0-7 and 8-11 and the used sets 220000 and
  # 230000 it met 3 of the 27 wrong values ok and none of the 3,842 right
  # ones.
  beyond_reserve_pair: true
  # A beam's dot lies on its laser's line: a chosen dot more than
  # max_symmetric_offline_px off it (plus twice the calibration's RMS
  # residual) whose distance from the line is also more than
  # offline_asymmetry_ratio times its profile's asymmetry (a spot merged
  # with the dot pulls it off the line only by making it asymmetric), while
  # the other dot is within that limit of its own line, is a light near the
  # line, and the pair is refused (ambiguous; both dots off: the rig is off,
  # which uncertainty.line_scale reports).  On the
  # tuning frames the beams' dots lie within 0.8 px of their lines; lights
  # paired as dots were 1.6-2.7 px off with distance / asymmetry 56-96,
  # dots pulled off by a merged bubble 6-18.  0 = off.
  max_symmetric_offline_px: 1.0
  offline_asymmetry_ratio: 30.0

limits:
  # Plausible laser ranges (m) and wall angles (deg) for a dot pair.
  min_range_m: 0.1
  max_range_m: 10.0
  psi_min_deg: 20.0
  psi_max_deg: 160.0
  # An ok frame's psi lies psi_margin_sigma sigma_psi inside the limits: a
  # pair whose angle reaches a limit within its noise is not shown to be
  # inside it (a lit bubble or light paired with a dot gives a range
  # difference, hence an angle, near the limits).  0 = the angle alone.
  psi_margin_sigma: 1.0

uncertainty:
  # Centroid uncertainty per coordinate (px):
  # sqrt(floor^2 + (noise_scale * noise)^2 + (albedo_scale * albedo)^2), the
  # noise term propagated from the background noise around each dot through
  # the windowed centroid, the albedo term s_b^4 kappa^2 / R^3 from the beam
  # width s_b and the wall's relative contrast kappa in a ring of radius R
  # around the dot (what the albedo-gradient correction leaves: large on a
  # dark or uneven patch of wall).  noise_scale covers the wall texture and
  # JPEG noise left by the background fit, which grow like the pixel noise
  # relative to the dot's signal.  The floor is the centroid error on an
  # untextured wall (noise and JPEG); noise_scale and albedo_scale are
  # maximum-likelihood fits to the centroid errors on rendered frames (see
  # docs/lvs.md).
  sigma_px_floor: 0.014
  # Factor on the three terms above: 1 fits the project's own frames (JPEG
  # quality 90, one beam and brightness); 1.54 is the maximum-likelihood
  # factor on the tuning scene families (lvs.families: beams of 1.5-3 mm,
  # brightness 15-60, JPEG quality 70-95, coloured walls, vignetting, light
  # gradients, bubbles), whose centroids err more (docs/lvs.md).
  scale: 1.54
  noise_scale: 4.6
  albedo_scale: 14.0
  # A term size_scale times the dot's fitted Gaussian width (px), inside the
  # bracket scaled by `scale`: the wall's texture under the dot and JPEG
  # bias the centroid by a fraction of the dot's size in the image, which
  # grows with the focal length and the beam (large close up on a long
  # lens).  0.004: the value for which the RMS of psi error / sigma_psi is
  # 1.0 on the tuning family rig_c (seeds 0-7, cameras of f = 1150-1900 px;
  # 1.13 without the term); the maximum-likelihood fit to the centroid
  # errors of all tuning families is 0.003, and 0.005 makes the sigma of the
  # project's own frames too generous for test_centroid_error_matches_
  # reported_sigma (docs/lvs.md, "Uncertainty").  0 = off.
  size_scale: 0.004
  # A term wide_scale times the cube of the dot's fitted width (px), added
  # to the variance after `scale`: a wide dot (a long lens close up) errs
  # more than the linear term says.  3e-4: on the tuning frames (seeds 0-7)
  # psi errors within 2 sigma_psi at 0.3-0.7 m on rig_c 91.5 -> 94.4 %, all
  # tuning families 97.2 -> 98.0 %; 2.4e-3 px at 2 px width, 0.15 px at
  # 8 px (the maximum-likelihood fit of a cubic term to the centroid errors
  # gives 1e-4; 3e-4 is chosen for the psi coverage).  0 = off.
  wide_scale: 0.0003
  # A dot's centroids in windows of one and two dot widths agree for a lone
  # (symmetric) dot; a bubble or particle overlapping it pulls them apart.
  # Their distance beyond this tolerance (px) is added to the dot's sigma.
  asymmetry_tol_px: 0.2
  # A dot lies on its laser's image line (lasers parallel to the camera
  # axis).  A distance |e| from the line beyond 3 sigma of the lone-dot model
  # plus line_tol_px means something overlaps the dot (a bubble merged with
  # it) or the rig is not what the configuration says; line_scale times the
  # excess is added to the dot's sigma (the bias along the line is not seen
  # directly: 3 covers about two thirds of simulated merged bubbles within
  # 2 sigma, see docs/lvs.md).  After `lvs calibrate` twice the calibration's
  # RMS residual is added to the tolerance.  line_scale: 0 turns it off.
  line_scale: 3.0
  line_tol_px: 0.05
  # A dot's profile skewed outwards along its laser's line (a spot in the
  # beam just before the wall, or an uneven light) moves it outwards: beyond
  # skew_tol_px, skew_scale times the excess skew is added to its sigma
  # (refused beyond detection.max_outward_skew_px).  skew_scale: 0 = off.
  skew_scale: 5.0
  skew_tol_px: 0.05
  # shift_scale times the albedo-gradient correction applied to a centroid
  # is added to its sigma: the correction assumes the ambient light and the
  # laser see the same gradient, which a light gradient breaks.
  shift_scale: 0.2
  # A dot wider than width_tol times the other dot (the beams are alike):
  # width_scale times the excess width (px) is added to its sigma (a spot
  # merged with it moves its centroid by about as much as it widens it).
  width_scale: 1.0
  width_tol: 1.35
  # Set a number to use a fixed centroid uncertainty instead.
  sigma_px: null
  # Prior on psi: Gaussian around 90 deg with this standard deviation (the
  # vehicle roughly faces the wall).  It only matters where the two ranges
  # no longer resolve the angle (beyond ~1 m with the default rig); there
  # it keeps d from being dragged down by noise in psi.  null = flat prior.
  psi_prior_sigma_deg: 30.0

control:
  # psi is not trusted when its standard deviation exceeds this (deg).
  max_sigma_psi_deg: 2.0
  # d is not trusted when its standard deviation exceeds this (m).
  max_sigma_d_m: 0.05
  # When psi is not trusted: "invalidate" -> lvs_valid = False;
  # "neutral" -> keep lvs_valid (if d is trusted) and send psi = 90 deg.
  # neutral is the default: with invalidate, sigma_psi (growing as L^2) keeps the wall
  # undetected until ~0.4 m at 0.2 px of noise, too late to brake (docs/simulation.md).
  psi_policy: neutral
  # With neutral, what a frame whose psi is not trusted sends (README "Trust policy"):
  # untrusted_distance: "axial" = (L1 + L2) / 2, which is d / sin(psi) (+100 % at a wall met
  # at 30 deg); "safe" = min(L1, L2) times the smallest sin(psi) over
  # psi +- untrusted_psi_sigmas * sigma_psi (clipped to limits.psi_min_deg..psi_max_deg;
  # .inf = the whole range). untrusted_angle: "neutral" = 90 deg (no yaw action); "bound" =
  # the end of that interval nearest 90 deg (90 when it holds 90).
  # axial / neutral stay the defaults: with the step's CRUISE/AVOID not holding heading, safe
  # gave 8-17 collisions in 1,000 baseline runs of the stress campaign (seeds 30001-31000,
  # none with axial): an under-estimated distance backs the vehicle off to ranges where psi
  # stays untrusted, it yaws away unchecked and loses the wall (README, Deviations).
  untrusted_distance: axial
  untrusted_angle: neutral
  untrusted_psi_sigmas: 3.0

tracking:
  # lvs measure over a sequence (a directory, a video, a camera) gates each
  # ok frame against the track of the two laser ranges (lvs.track): the
  # innovation (in sigma, with max_step_fraction of relative range change
  # allowed per frame) above gate_sigma gives status "jump"; that many
  # consecutive agreeing frames (reacquire_frames) start a new track, and so
  # does an ok frame after max_gap_frames frames without one.
  enabled: true
  gate_sigma: 6.0
  max_step_fraction: 0.05
  reacquire_frames: 3
  max_gap_frames: 10
  # The outlier gate of the trust policy (lvs.track.Gate; README "Trust policy"): with
  # --control over a sequence, a frame whose d, d_axis or psi jumps against the track by more
  # than the change the vehicle can make per frame (d_step_m, axis_step_m, psi_step_deg: the
  # largest second differences per frame of the simulated campaign's true values at the
  # controller's 5 Hz, 0.031 m, 0.055 m (p99.9) and 8.0 deg, rounded up) plus step_gate_sigma
  # sigmas is sent with lvs_valid false until the next frame confirms it; so is the first
  # frame of a track. Against a lone candidate frame (no rate known) the allowance is the
  # change per frame instead (d_rate_m, axis_rate_m, psi_rate_deg: the largest first
  # differences, 0.17 m, 0.43 m and 10.2 deg, rounded up). max_gap_frames frames without an
  # accepted one drop the track.
  step_gate: true
  step_gate_sigma: 3.0
  d_step_m: 0.035
  axis_step_m: 0.06
  psi_step_deg: 9.0
  d_rate_m: 0.2
  axis_rate_m: 0.45
  psi_rate_deg: 11.0
