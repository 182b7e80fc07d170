"""Closed-loop scenarios: the vehicle, the wall, the sensors and a controller in the loop.

A scenario file (``fuzzygen/sim/scenarios/*.yaml``) sets the scene and the initial condition;
:func:`simulate` runs it for one or many runs at once (the runs are stepped in lock-step, the
dynamics vectorised over them) and returns a :class:`Result` with every signal at the control
rate and the metrics of each run.

World frame: NED (x north, y east, z down); the wall is a vertical plane, by default x = 0 with
its normal pointing north, the vehicle south of it. Each control period (the controller file's
``control_period_s``, 0.2 s):

1. the LVS and the depth sensor sample the state (noise drawn in advance from the run's seed,
   so the C and the reference see exactly the same noise);
2. the scenario's own supervisor (the turn-away manoeuvre, not part of the controller) may set
   a new psi_ref;
3. the controller turns the measurements into three ESC pulses;
4. the dynamics are integrated over the period with fixed-step RK4 (``integration_step_s``),
   the pulses held (zero-order hold), the thrusters lagging behind them; the hull's clearance
   to the wall is checked after every step.

The turn-away (the paper's Figs. 15-16): once the vehicle has held d_ref within ``band_m`` for
``hold_s`` seconds (in AVOID, judged on the measurements), psi_ref ramps from its value up to
``psi_ref_max_deg`` at ``rate_deg_s`` (psi > 90 deg is nose to port, so this turns left). When
the LVS loses the wall the C goes HOLD. psi_ref stays turned while it
cruises away (if the wall comes back into view the C avoids again with the turned psi_ref, so
the turn continues); the C itself holds for as long as the wall stays lost, so the mission
calls ``fz_forget_obstacle`` after the C has held for ``hold_steps`` periods while turning (the
decision to leave is the mission's); after ``reset_after_s`` of cruising, psi_ref is set back to
``resume_psi_ref_deg`` for the next obstacle and the cycle re-arms.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import yaml

from .. import model
from ..fixed import LVS_D_ONLY
from ..model import System
from . import controllers as ctl
from .imu import ImuSensor
from .sensors import DepthSensor, LaserSensor, Wall
from .vehicle import Vehicle

# phases of the scenario supervisor
APPROACH, TURNING, RESUMED = 0, 1, 2
PHASES = ("approach", "turning", "resumed")


@dataclass(frozen=True)
class TurnAway:
    hold_s: float = 10.0
    band_m: float = 0.05
    rate_deg_s: float = 15.0
    psi_ref_max_deg: float = 180.0
    resume_psi_ref_deg: float = 90.0
    reset_after_s: float = 5.0


@dataclass(frozen=True)
class RunSetup:
    """What varies from run to run (the campaign draws these)."""

    distance_m: float = 3.0        # laser-midpoint distance to the wall at t = 0
    psi_hat_deg: float = 90.0      # orientation to the wall at t = 0, LVS convention
    lateral_m: float = 0.0         # position along the wall
    depth_m: float = 1.0
    speed_mps: float = 0.0         # initial surge speed through the water
    current_mps: float = 0.0
    current_dir_deg: float = 0.0   # direction the water flows to, from the wall normal (0: into the wall)
    sigma_px: float = 0.1          # LVS centroid noise
    dropout: float = 0.0           # LVS frame dropout probability
    seed: int = 0
    # --- stress conditions (fuzzygen.sim.stress); the defaults change nothing. Their random
    # draws come from SeedSequence([seed, 0x57E5]), so the baseline noise of a seed is unchanged.
    mass_factor: float = 1.0       # mass, I_z, weight and buoyancy (the trim kept)
    added_mass_factor: float = 1.0  # X_udot, Y_vdot, Z_wdot, N_rdot
    drag_factor: float = 1.0       # every linear and quadratic damping coefficient
    thrust_gain: tuple = (1.0, 1.0, 1.0)   # right, left, vertical thrust / nominal
    munk_factor: float | None = None       # None: the vehicle file's
    lag_s: float | None = None             # thruster time constant; None: the vehicle file's
    reverse_ratio: float | None = None     # ESC reverse / forward thrust; None: the vehicle file's
    esc_exponent: float | None = None      # ESC map exponent (2: quadratic); None: the file's
    burst_rate: float = 0.0        # probability per frame that a dropout burst starts
    burst_max: int = 0             # burst length drawn uniformly in 1..burst_max frames
    outlier_rate: float = 0.0      # probability per frame that one dot is moved
    outlier_px: tuple = (2.0, 40.0)  # how far (uniform, random direction in the image)
    period_jitter: float = 0.0     # each control interval is T (1 + jitter U(-1, 1))
    delay_s: float = 0.0           # transport delay of the pulses (<= one control period)


@dataclass(frozen=True)
class Scenario:
    name: str = "scenario"
    description: str = ""
    duration_s: float = 40.0
    integration_step_s: float = 0.01
    controller: str | None = None          # controller file; None: firmware/controllers/openrov.yaml
    controller_kind: str = "c"
    vehicle: str | None = None             # vehicle file; None: the packaged OpenROV file
    vehicle_overrides: dict = field(default_factory=dict)
    wall: Wall = field(default_factory=Wall)
    sensor: LaserSensor = field(default_factory=LaserSensor)
    depth_sensor: DepthSensor = field(default_factory=DepthSensor)
    imu: ImuSensor = field(default_factory=ImuSensor)
    depth_ref_m: float | None = 1.0
    cruise_thrust: float | None = None     # None: the controller file's supervisor.cruise_thrust
    turn_away: TurnAway | None = None
    run: RunSetup = field(default_factory=RunSetup)
    settle_band_m: float = 0.02
    acceptance: dict = field(default_factory=dict)
    source: str = ""

    @classmethod
    def from_yaml(cls, path: str | Path) -> "Scenario":
        path = Path(path)
        data = yaml.safe_load(path.read_text()) or {}
        return cls.from_dict(data, base_dir=path.parent, source=str(path))

    @classmethod
    def from_dict(cls, data: dict, base_dir: Path | None = None, source: str = "<dict>") -> "Scenario":
        data = dict(data)
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"{source}: unknown scenario keys {sorted(unknown)}")

        def sub(key, klass):
            d = data.pop(key, None)
            if d is None:
                return None
            bad = set(d) - {f.name for f in fields(klass)}
            if bad:
                raise ValueError(f"{source}: unknown keys in '{key}': {sorted(bad)}")
            return klass(**d)

        kw = {}
        for key, klass in (("wall", Wall), ("sensor", LaserSensor), ("depth_sensor", DepthSensor),
                           ("imu", ImuSensor), ("run", RunSetup)):
            v = sub(key, klass)
            if v is not None:
                kw[key] = v
        if "turn_away" in data:
            kw["turn_away"] = sub("turn_away", TurnAway)
        for key in ("controller", "vehicle"):
            p = data.pop(key, None)
            if p is not None and base_dir is not None and not Path(p).is_absolute():
                p = str((base_dir / p).resolve())
            kw[key] = p
        acc = data.get("acceptance") or {}
        if "settle_band_m" in acc and "settle_band_m" not in data:
            data["settle_band_m"] = float(acc["settle_band_m"])
        kw.update(data)
        return cls(source=source, **kw)

    def with_(self, **kw) -> "Scenario":
        return replace(self, **kw)

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("source")
        return d


def load_system(scn: Scenario) -> System:
    return model.load_system(scn.controller or ctl.default_controller_path())


def load_vehicle(scn: Scenario) -> Vehicle:
    try:
        return Vehicle.from_yaml(scn.vehicle, **dict(scn.vehicle_overrides))
    except (OSError, ValueError, TypeError, KeyError, AttributeError, yaml.YAMLError) as exc:
        from ..errors import FuzzygenError
        what = f"missing field {exc}" if isinstance(exc, KeyError) else str(exc)
        raise FuzzygenError(f"vehicle file: {what}", file=str(scn.vehicle or "the packaged vehicle file")) from None


# --- results --------------------------------------------------------------------------------


@dataclass
class Result:
    """Signals (n_runs, n_steps) at the control instants and per-run metrics (n_runs,)."""

    scenario: Scenario
    kind: str
    setups: list[RunSetup]
    t: np.ndarray
    signals: dict[str, np.ndarray]
    metrics: dict[str, np.ndarray]
    d_ref_m: float
    elapsed_s: float = 0.0

    @property
    def n(self) -> int:
        return len(self.setups)

    def sig(self, name: str, i: int = 0) -> np.ndarray:
        return self.signals[name][i]

    def metric(self, name: str, i: int = 0):
        v = self.metrics[name][i]
        return v.item() if hasattr(v, "item") else v

    def summary(self, i: int = 0) -> dict:
        return {k: self.metric(k, i) for k in self.metrics}


# --- the loop -----------------------------------------------------------------------------------


def _noise(setups: list[RunSetup], n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-run noise drawn from the run's seed: (n, K, 5) normals and (n, K) dropout uniforms."""
    normals = np.empty((len(setups), n_steps, 5))
    drops = np.empty((len(setups), n_steps))
    for i, s in enumerate(setups):
        rng = np.random.default_rng(np.random.SeedSequence([int(s.seed), 0x5eed]))
        normals[i] = rng.standard_normal((n_steps, 5))
        drops[i] = rng.random(n_steps)
    return normals, drops


STRESS_FIELDS = ("mass_factor", "added_mass_factor", "drag_factor", "munk_factor", "lag_s", "reverse_ratio",
                 "esc_exponent")


def _stress_noise(setups: list[RunSetup], n_steps: int) -> dict:
    """Per-run stress draws (bursts, outliers, period jitter) from SeedSequence([seed, 0x57E5])."""
    n = len(setups)
    burst = np.zeros((n, n_steps), dtype=bool)
    outlier = np.zeros((n, n_steps, 4))
    jitter = np.zeros((n, n_steps))
    for i, s in enumerate(setups):
        rng = np.random.default_rng(np.random.SeedSequence([int(s.seed), 0x57E5]))
        starts = rng.random(n_steps) < s.burst_rate
        lengths = rng.integers(1, max(1, int(s.burst_max)) + 1, n_steps)
        if s.burst_max > 0:
            for k in np.flatnonzero(starts):
                burst[i, k:k + lengths[k]] = True
        hit = rng.random(n_steps) < s.outlier_rate
        dot = rng.integers(0, 2, n_steps)
        mag = rng.uniform(s.outlier_px[0], s.outlier_px[1], n_steps)
        ang = rng.uniform(0.0, 2 * np.pi, n_steps)
        for k in np.flatnonzero(hit):
            outlier[i, k, 2 * dot[k]] = mag[k] * np.cos(ang[k])
            outlier[i, k, 2 * dot[k] + 1] = mag[k] * np.sin(ang[k])
        jitter[i] = s.period_jitter * rng.uniform(-1.0, 1.0, n_steps)
    return {"burst": burst, "outlier": outlier, "jitter": jitter}


def perturbed_vehicle(vehicle: Vehicle, setups: list[RunSetup]) -> Vehicle:
    """The vehicle with each run's model factors (arrays over runs; floats for one run)."""
    if all(getattr(s, f) == getattr(RunSetup, f) for s in setups for f in STRESS_FIELDS):
        return vehicle
    one = len(setups) == 1

    def col(name, default):
        a = np.array([default if getattr(s, name) is None else float(getattr(s, name)) for s in setups])
        return float(a[0]) if one else a

    mf, am, dr = col("mass_factor", 1.0), col("added_mass_factor", 1.0), col("drag_factor", 1.0)
    kw = {"mass": vehicle.mass * mf, "I_z": vehicle.I_z * mf, "weight": vehicle.weight * mf,
          "buoyancy": vehicle.buoyancy * mf, "munk_factor": col("munk_factor", vehicle.munk_factor)}
    for c in ("X_udot", "Y_vdot", "Z_wdot", "N_rdot"):
        kw[c] = getattr(vehicle, c) * am
    for c in ("X_u", "Y_v", "Z_w", "N_r", "X_uu", "Y_vv", "Z_ww", "N_rr"):
        kw[c] = getattr(vehicle, c) * dr
    th, esc = vehicle.thrusters, vehicle.thrusters.esc
    shape = (lambda a: a) if one else (lambda a: a[:, None])      # (n, 1) against pulses (n, 3)
    esc = replace(esc, reverse_ratio=shape(col("reverse_ratio", esc.reverse_ratio)),
                  exponent=shape(col("esc_exponent", esc.exponent)))
    th = replace(th, esc=esc, time_constant_s=col("lag_s", th.time_constant_s))
    return replace(vehicle, thrusters=th, **kw)


def _clearance(vehicle: Vehicle, wall: Wall, x, y, psi, trig):
    """Minimum distance of the hull's corners to the wall (<= 0: contact)."""
    c, s = trig.cos(psi), trig.sin(psi)
    n0, n1 = wall.normal
    # distance of a body point (bx, by): offset - n . (p + R b)
    base = wall.offset_m - (n0 * x + n1 * y)
    hl, hw = vehicle.length / 2, vehicle.width / 2
    ax = n0 * c + n1 * s          # n . R e_x
    ay = -n0 * s + n1 * c         # n . R e_y
    return base - hl * abs(ax) - hw * abs(ay) if trig is math else base - hl * np.abs(ax) - hw * np.abs(ay)


def simulate(scn: Scenario, setups: list[RunSetup] | None = None, kind: str | None = None,
             system: System | None = None, vehicle: Vehicle | None = None, batch=None) -> Result:
    """Run the scenario for each setup (default: the scenario's own run) with one controller kind."""
    import time

    t_start = time.perf_counter()
    setups = list(setups) if setups is not None else [scn.run]
    n = len(setups)
    kind = kind or scn.controller_kind
    system = system or load_system(scn)
    vehicle = vehicle or load_vehicle(scn)
    if batch is None:
        batch = ctl.make(kind, system, n)
    else:
        batch.reset()
    if scn.cruise_thrust is not None:
        batch.set_cruise_thrust(float(scn.cruise_thrust))
    T = system.control_period_s
    n_sub = max(1, int(round(T / scn.integration_step_s)))
    h = T / n_sub
    K = int(round(scn.duration_s / T)) + 1
    vehicle = perturbed_vehicle(vehicle, setups)
    gains = np.array([[float(g) for g in s.thrust_gain] for s in setups])          # (n, 3)
    stress = _stress_noise(setups, K)
    delays = np.array([float(s.delay_s) for s in setups])
    if np.any(delays > T + 1e-12) or np.any(delays < 0):
        raise ValueError("delay_s must be within [0, control period]")
    n_delay = np.rint(delays / h).astype(int)                                       # substeps
    f_prev = np.zeros((n, 3))
    t_now = 0.0
    t_act = np.zeros((n, K))
    sup = system.vehicle.supervisor
    d_ref = float(sup.d_ref_m)
    wall = scn.wall
    sensor = replace(scn.sensor, camera_x_m=vehicle.camera_x)
    gate = sensor.new_gate(n)      # the trust policy's outlier gate (state per run)
    scalar = n == 1

    # initial state
    arr = lambda attr: np.array([float(getattr(s, attr)) for s in setups])  # noqa: E731
    d0, ph0, lat0 = arr("distance_m"), arr("psi_hat_deg"), arr("lateral_m")
    heading = np.radians(wall.normal_deg + 90.0 - ph0)
    nx, ny = wall.normal
    tx, ty = -ny, nx
    cam_x = wall.offset_m * nx - d0 * nx + lat0 * tx
    cam_y = wall.offset_m * ny - d0 * ny + lat0 * ty
    x0 = cam_x - vehicle.camera_x * np.cos(heading)
    y0 = cam_y - vehicle.camera_x * np.sin(heading)
    state = [x0, y0, arr("depth_m"), heading, arr("speed_mps"), np.zeros(n), np.zeros(n), np.zeros(n),
             np.zeros(n), np.zeros(n), np.zeros(n)]
    cdir = np.radians(wall.normal_deg + arr("current_dir_deg"))
    cur = [arr("current_mps") * np.cos(cdir), arr("current_mps") * np.sin(cdir), np.zeros(n)]
    sig_px, p_drop = arr("sigma_px"), arr("dropout")
    normals, drops = _noise(setups, K)
    drops = np.where(stress["burst"], -1.0, drops)      # a burst frame is always dropped
    imu_bias, imu_noise = scn.imu.draws([s.seed for s in setups], K)
    depth_ref = np.full(n, np.nan if scn.depth_ref_m is None else float(scn.depth_ref_m))

    names = ("x", "y", "z", "heading_deg", "u", "v", "w", "r_deg_s", "f_right", "f_left", "f_vertical",
             "d_true", "psi_true", "clearance", "d_hat", "psi_hat", "valid", "lvs_status", "depth_meas", "mode",
             "t_n1", "t_n2_rm", "t_n2_lm", "t_z", "thrust_rm", "thrust_lm", "thrust_v",
             "pulse_rm", "pulse_lm", "pulse_v", "psi_ref", "phase")
    S = {k: np.empty((n, K)) for k in names}
    min_d = np.full(n, np.inf)
    min_clear = np.full(n, np.inf)
    t_collide = np.full(n, np.nan)

    # scenario supervisor state
    ta = scn.turn_away
    phase = np.full(n, APPROACH, dtype=np.int8)
    held = np.zeros(n)
    psi_ref = np.full(n, float(sup.psi_ref_deg))
    t_turn = np.full(n, np.nan)
    t_lost = np.full(n, np.nan)
    t_resume = np.full(n, np.nan)
    last_mode = np.zeros(n, dtype=np.int8)
    cruised = np.zeros(n)
    blind_held = np.zeros(n, dtype=np.int64)
    seen_heading = np.full(n, np.nan)     # the IMU heading and psi_hat of the last sighting (the mission's)
    seen_psi = np.full(n, np.nan)

    jitter = stress["jitter"]
    stressed = bool(np.any(jitter != 0.0) or np.any(n_delay > 0) or np.any(gains != 1.0))
    t_run = np.zeros(n)             # each run's own clock (control intervals jitter per run)
    for k in range(K):
        t = k * T
        t_act[:, k] = t_run
        x, y, z, psi = (np.asarray(state[i], dtype=float).reshape(n) for i in range(4))
        d_hat, psi_hat, lvs_status, _, _ = sensor.measure(x, y, psi, wall, normals[:, k, :4], drops[:, k],
                                                          sigma_px=sig_px, dropout=p_drop,
                                                          outlier_px=stress["outlier"][:, k, :], gate=gate)
        valid = lvs_status >= LVS_D_ONLY    # d_hat usable
        depth_meas = scn.depth_sensor.measure(z, normals[:, k, 4])
        heading_meas = scn.imu.measure(psi, t, imu_bias, imu_noise[:, k])

        if ta is not None:
            seen = valid & np.isfinite(heading_meas)
            seen_heading = np.where(seen, heading_meas, seen_heading)
            seen_psi = np.where(seen, psi_hat, seen_psi)
            in_band = (last_mode == ctl.AVOID) & valid & (np.abs(np.nan_to_num(d_hat, nan=1e9) - d_ref) <= ta.band_m)
            held = np.where((phase == APPROACH) & in_band, held + T, 0.0)
            start = (phase == APPROACH) & (held >= ta.hold_s - 1e-9)
            phase = np.where(start, TURNING, phase)
            t_turn = np.where(start & np.isnan(t_turn), t, t_turn)
            turning = phase == TURNING
            psi_ref = np.where(turning, np.minimum(psi_ref + ta.rate_deg_s * T, ta.psi_ref_max_deg), psi_ref)
            lost = turning & (last_mode == ctl.HOLD)
            t_lost = np.where(lost & np.isnan(t_lost), t, t_lost)
            # the C holds while the frames stay lost (it never drives blind by itself); having
            # turned the vehicle away, the mission decides to leave after hold_steps lost periods
            blind_held = np.where(lost, blind_held + 1, 0)
            leave = blind_held >= int(sup.hold_steps)
            batch.forget_obstacle(leave)
            # and leaves at the orientation it turned to: the heading that puts psi_hat at psi_ref,
            # from the last sighting (its heading and psi_hat), held from the next step on
            batch.set_heading_hold(leave, (seen_heading - (psi_ref - seen_psi)) % 360.0, heading_meas)
            resumed = turning & (last_mode == ctl.CRUISE)
            t_resume = np.where(resumed & np.isnan(t_resume), t, t_resume)
            phase = np.where(resumed, RESUMED, phase)
            # cruising away: psi_ref stays turned; seeing the wall again continues the turn; after
            # reset_after_s of cruising psi_ref goes back for the next obstacle and the cycle re-arms
            away = phase == RESUMED
            cruised = np.where(away & (last_mode == ctl.CRUISE), cruised + T, 0.0)
            again = away & (last_mode == ctl.AVOID)
            phase = np.where(again, TURNING, phase)
            rearm = away & (cruised >= ta.reset_after_s - 1e-9)
            phase = np.where(rearm, APPROACH, phase)
            psi_ref = np.where(rearm, ta.resume_psi_ref_deg, psi_ref)
            batch.set_psi_ref(psi_ref)

        out = batch.step(d_hat, psi_hat, lvs_status, depth_meas, depth_ref, heading_meas)
        last_mode = out["mode"]

        S["x"][:, k], S["y"][:, k], S["z"][:, k] = x, y, z
        S["heading_deg"][:, k] = np.degrees(psi)
        for j, key in ((4, "u"), (5, "v"), (6, "w")):
            S[key][:, k] = state[j]
        S["r_deg_s"][:, k] = np.degrees(state[7])
        S["f_right"][:, k], S["f_left"][:, k], S["f_vertical"][:, k] = state[8], state[9], state[10]
        S["d_true"][:, k] = sensor.true_distance(x, y, psi, wall)
        S["psi_true"][:, k] = wall.psi_hat_of(psi)
        S["clearance"][:, k] = _clearance(vehicle, wall, x, y, psi, np)
        S["d_hat"][:, k], S["psi_hat"][:, k], S["valid"][:, k] = d_hat, psi_hat, valid
        S["lvs_status"][:, k] = lvs_status
        S["depth_meas"][:, k] = depth_meas
        S["mode"][:, k] = out["mode"]
        for key in ("t_n1", "t_n2_rm", "t_n2_lm", "t_z"):
            S[key][:, k] = out[key]
        S["thrust_rm"][:, k], S["thrust_lm"][:, k], S["thrust_v"][:, k] = out["thrust"].T
        S["pulse_rm"][:, k], S["pulse_lm"][:, k], S["pulse_v"][:, k] = out["pulse_us"].T
        S["psi_ref"][:, k] = psi_ref
        S["phase"][:, k] = phase

        if k == K - 1:
            break
        f_cmd = vehicle.thrusters.command_N(out["pulse_us"]) * gains      # (n, 3)
        if scalar and not stressed:
            s_ = [float(np.asarray(v).reshape(-1)[0]) for v in state]
            fc = [float(f_cmd[0, j]) for j in range(3)]
            cu = [float(c[0]) for c in cur]
            md, mc = float(min_d[0]), float(min_clear[0])
            cam = vehicle.camera_x
            for i in range(n_sub):
                if not math.isnan(t_collide[0]):
                    break                  # a vehicle that hit the wall stays where it hit
                s_ = vehicle.rk4(s_, fc, cu, h, math)
                xx, yy, pp = s_[0], s_[1], s_[3]
                dd = wall.distance(xx + cam * math.cos(pp), yy + cam * math.sin(pp))
                cl = _clearance(vehicle, wall, xx, yy, pp, math)
                if dd < md:
                    md = dd
                if cl < mc:
                    mc = cl
                if cl <= 0.0 and math.isnan(t_collide[0]):
                    t_collide[0] = t + (i + 1) * h
            min_d[0], min_clear[0] = md, mc
            state = [np.array([v]) for v in s_]
            t_run = t_run + T
        else:
            hk = h * (1.0 + jitter[:, k]) if stressed else h       # per-run step length
            for i in range(n_sub):
                late = (i < n_delay)[:, None]                      # the transport delay
                fa = np.where(late, f_prev, f_cmd)
                new = vehicle.rk4(state, [fa[:, 0], fa[:, 1], fa[:, 2]], cur, hk, np)
                stuck = np.isfinite(t_collide)
                if stuck.any():            # a vehicle that hit the wall stays where it hit
                    new = [np.where(stuck, a, b) for a, b in zip(state, new)]
                state = new
                dd = sensor.true_distance(state[0], state[1], state[3], wall)
                cl = _clearance(vehicle, wall, state[0], state[1], state[3], np)
                np.minimum(min_d, dd, out=min_d)
                np.minimum(min_clear, cl, out=min_clear)
                hit = (cl <= 0.0) & np.isnan(t_collide)
                if hit.any():
                    t0 = t_run if stressed else t
                    t_collide[hit] = (t0 + (i + 1) * hk * np.ones(n))[hit]
            t_run = t_run + n_sub * hk
            f_prev = f_cmd
    tt = np.arange(K) * T
    S["t_actual"] = t_act
    metrics = _metrics(scn, S, tt, d_ref, min_d, min_clear, t_collide, t_turn, t_lost, t_resume, depth_ref,
                       tuple(float(system.vehicle.pwm[k].neutral_us) for k in ("right", "left")))
    return Result(scenario=scn, kind=batch.kind, setups=setups, t=tt, signals=S, metrics=metrics,
                  d_ref_m=d_ref, elapsed_s=time.perf_counter() - t_start)


def settling_time(t: np.ndarray, err: np.ndarray, band: float) -> float:
    """First time after which |err| stays <= band up to the last sample (NaN if it never does)."""
    outside = np.flatnonzero(~(np.abs(err) <= band))
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return float("nan") if last == t.size - 1 else float(t[last + 1])


def _metrics(scn, S, t, d_ref, min_d, min_clear, t_collide, t_turn, t_lost, t_resume, depth_ref,
             neutral_us=(1500.0, 1500.0)) -> dict:
    n = S["d_true"].shape[0]
    band = scn.settle_band_m
    m = {k: np.full(n, np.nan) for k in ("t_detect", "settle_s", "settle_after_detect_s", "final_error_m",
                                          "final_band_m", "window_end_s", "depth_error_m", "depth_settle_s",
                                          "depth_rise_s", "min_distance_hold_m", "in_band_5cm_20s", "crossings_per_min")}
    tail = 5.0
    for i in range(n):
        avoid = np.flatnonzero(S["mode"][i] == ctl.AVOID)
        if avoid.size:
            m["t_detect"][i] = t[avoid[0]]
        end = t_turn[i] if np.isfinite(t_turn[i]) else t[-1] + 1e-9
        w = t <= end
        m["window_end_s"][i] = min(end, t[-1])
        err = S["d_true"][i, w] - d_ref
        ts = settling_time(t[w], err, band)
        m["settle_s"][i] = ts
        if np.isfinite(ts) and np.isfinite(m["t_detect"][i]):
            m["settle_after_detect_s"][i] = ts - m["t_detect"][i]
        last = t[w] >= t[w][-1] - tail
        m["final_error_m"][i] = float(np.mean(err[last]))
        m["final_band_m"][i] = float(np.max(np.abs(err[last])))
        if avoid.size:
            m["min_distance_hold_m"][i] = float(np.min(S["d_true"][i, w][t[w] >= t[avoid[0]]]))
            # the acceptance figure of the stress campaign: within +-5 cm from 20 s after detection
            # to the end of the hold window (0 when that window is empty)
            late = w & (t >= t[avoid[0]] + 20.0)
            m["in_band_5cm_20s"][i] = float(late.any() and bool(np.all(np.abs(S["d_true"][i, late] - d_ref) <= 0.05)))
            # neutral crossings per minute: forward <-> reverse changes of each horizontal pulse
            # after detection (neutral samples skipped), the larger of the two thrusters
            after = w & (t >= t[avoid[0]])
            span = max(float(t[after][-1] - t[after][0]), 1e-9) if after.sum() > 1 else float("nan")
            rates = []
            for key, nu in zip(("pulse_rm", "pulse_lm"), neutral_us):
                p_ = S[key][i, after] - nu
                sg = np.sign(p_[p_ != 0])
                rates.append(60.0 * float(np.count_nonzero(np.diff(sg))) / span)
            m["crossings_per_min"][i] = max(rates)
        else:
            m["in_band_5cm_20s"][i] = 0.0
        if np.isfinite(depth_ref[i]):
            ez = S["z"][i] - depth_ref[i]
            m["depth_error_m"][i] = float(np.mean(ez[t >= t[-1] - tail]))
            m["depth_settle_s"][i] = settling_time(t, ez - m["depth_error_m"][i], 0.02)
            # rise time: first time 90 % of the depth step is covered (NaN without a step)
            step = depth_ref[i] - S["z"][i][0]
            if abs(step) > 1e-6:
                done = np.flatnonzero((S["z"][i] - S["z"][i][0]) / step >= 0.9)
                if done.size:
                    m["depth_rise_s"][i] = float(t[done[0]])
    m["min_distance_m"] = min_d
    m["min_clearance_m"] = min_clear
    m["collided"] = np.isfinite(t_collide)
    m["t_collision_s"] = t_collide
    m["t_turn_s"] = t_turn
    m["t_lost_s"] = t_lost
    m["t_resume_s"] = t_resume
    m["final_distance_m"] = S["d_true"][:, -1]
    m["final_psi_true_deg"] = S["psi_true"][:, -1]
    return m


def scenario_dir() -> Path:
    from importlib import resources
    return Path(str(resources.files("fuzzygen.sim") / "scenarios"))


def find_scenario(name_or_path: str | Path) -> Path:
    """A scenario file: a path, or the name of a packaged scenario (``fig14``)."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    q = scenario_dir() / (p.name if p.suffix == ".yaml" else f"{p.name}.yaml")
    if q.is_file():
        return q
    raise FileNotFoundError(f"no scenario file '{name_or_path}' (packaged: "
                            f"{', '.join(sorted(x.stem for x in scenario_dir().glob('*.yaml')))})")


def load_scenario(name_or_path: str | Path, controller: str | None = None) -> Scenario:
    """A scenario (:func:`find_scenario`) for the command line: a bad file is a FuzzygenError
    naming it; ``controller`` replaces the scenario's controller file."""
    from ..errors import FuzzygenError
    from . import scenario_io
    try:
        path = find_scenario(name_or_path)
    except OSError as exc:
        raise FuzzygenError(str(exc), file=str(name_or_path)) from None
    scn = scenario_io.load(path)
    return scn.with_(controller=controller) if controller else scn


def check_acceptance(res: Result, i: int = 0) -> list[tuple[str, bool, str]]:
    """The scenario's acceptance criteria for run ``i``: (name, passed, detail) per criterion.

    Criteria (each only when the scenario's ``acceptance`` block sets it): ``settle_band_m``
    (settled: |d - d_ref| <= band over the last 5 s of the hold window and a finite settling
    time), ``min_distance_m`` (the laser midpoint never closer to the wall), and always: no
    contact of the hull with the wall.
    """
    acc = res.scenario.acceptance or {}
    m = res.summary(i)
    out = [("no collision", not m["collided"],
            "hull never touched the wall" if not m["collided"] else f"hull hit the wall at t = {m['t_collision_s']:.2f} s")]
    if "settle_band_m" in acc:
        band = float(acc["settle_band_m"])
        ok = bool(np.isfinite(m["settle_s"]) and m["final_band_m"] <= band)
        out.append((f"settles at d_ref +- {band * 100:g} cm", ok,
                    f"settling time {m['settle_s']:.1f} s ({m['settle_after_detect_s']:.1f} s after detection), "
                    f"final error {m['final_error_m'] * 1e3:+.1f} mm, last 5 s within "
                    f"{m['final_band_m'] * 1e3:.1f} mm"))
    if "min_distance_m" in acc:
        lim = float(acc["min_distance_m"])
        out.append((f"never closer than {lim:g} m", bool(m["min_distance_m"] >= lim),
                    f"min distance {m['min_distance_m']:.3f} m"))
    return out
