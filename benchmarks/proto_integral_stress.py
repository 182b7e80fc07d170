"""Prototype for stress issue item 7 (integral action on the distance loop), measured, not shipped:
the stress campaign with the float C step (kind 'c') built from a patched copy of the firmware tree,
so nothing in the shipped C, assembly or configuration changes.

    PYTHONPATH=. .venv/bin/python benchmarks/proto_integral_stress.py current,bursts 300 30001 out.json

The patch (``PATCHES`` below, applied to a copy of firmware/ under build/proto_integral/): a state
field ``i_n1`` (thrust fraction) and, in ``fz_step``,
  * AVOID, after the distance table: when the distance FPD had a previous error, |e_d| <= FZ_INT_BAND_M
    and |e_d - e_prev| <= FZ_INT_BAND_DE * dt (the step is near d_ref and not closing fast), i_n1 +=
    FZ_INT_KI * period_s * e_d, clamped to [-FZ_INT_MAX, FZ_INT_MAX_FWD]; T_N1 = table + i_n1 (before
    the hysteresis and the mixing, as every other T_N1);
  * HOLD after a near sighting, first hold_steps periods: min(0, table(e_last, 0) + i_n1) (the thrust
    that held the vehicle); with FZ_INT_HOLD=2 afterwards min(0, i_n1) for as long as the frames stay
    lost (the disturbance estimate, reverse only) instead of neutral; FZ_INT_HOLD=0: HOLD unchanged;
  * CRUISE, fz_forget_obstacle() and fz_state_init(): i_n1 = 0.
Defaults: the variant measured in docs/simulation.md ("Integral action on the distance loop").
Environment: PROTO_INTEGRAL=0 runs the shipped step unpatched (the figures of `fuzzygen campaign
--stress`); PROTO_DEFS overrides the constants, e.g. "FZ_INT_KI=0.15f FZ_INT_BAND_M=0.3f".

Prints the stress table plus, per condition, the share of runs within +-5 cm of d_ref from 20 s
after detection to the end of the run (the campaign's ``in band``, ``in_band_5cm_20s``) and the
final error (mean of the last 5 s) p5 / median / p95; out.json has every run's metrics
(``--paired BEFORE.json AFTER.json`` prints the paired collision changes of two such files).
``--cli ARGS...`` runs ``fuzzygen ARGS`` on the patched tree (e.g. ``--cli simulate fig14 --check``).
``--trust CONDITION SEED N`` simulates N runs in one batch and splits the in-band share by how often
the LVS trusted psi (psi_hat != 90 deg exactly, the `neutral` policy's untrusted value) in the valid
frames from 20 s after detection on.
"""
import hashlib
import json
import os
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # this checkout's fuzzygen

import numpy as np  # noqa: E402

from fuzzygen import cbind  # noqa: E402
from fuzzygen.sim import stress  # noqa: E402
from fuzzygen.sim.scenario import load_scenario  # noqa: E402

ON = os.environ.get("PROTO_INTEGRAL", "1") != "0"
DEFS = tuple(f"#define {d.split('=', 1)[0]} {d.split('=', 1)[1]}" for d in os.environ.get("PROTO_DEFS", "").split())

CONSTANTS = """/* prototype: integral action on the distance loop (benchmarks/proto_integral_stress.py) */
%s
#ifndef FZ_INT_KI
#define FZ_INT_KI 0.03f /* per second, per metre of e_d */
#endif
#ifndef FZ_INT_BAND_M
#define FZ_INT_BAND_M 0.5f
#endif
#ifndef FZ_INT_BAND_DE
#define FZ_INT_BAND_DE 0.1f /* m/s */
#endif
#ifndef FZ_INT_MAX
#define FZ_INT_MAX 0.15f
#endif
#ifndef FZ_INT_MAX_FWD
#define FZ_INT_MAX_FWD FZ_INT_MAX
#endif
#ifndef FZ_INT_HOLD
#define FZ_INT_HOLD 2
#endif
#ifndef FZ_PROTO_AVOID_HEADING
#define FZ_PROTO_AVOID_HEADING 0 /* 1: in AVOID with psi_hat exactly 90 (untrusted), the heading hold */
#endif
"""

#: (file, anchor, replacement): each anchor must occur exactly once in the shipped file
PATCHES = (
    ("include/fz_step.h",
     "} fz_state_t;",
     "    float i_n1;\n} fz_state_t;"),
    ("src/fz_step.c",
     "#define FZ_WALL_AHEAD_DEG 90.0f\n",
     "#define FZ_WALL_AHEAD_DEG 90.0f\n@CONSTANTS@"),
    ("src/fz_step.c",
     "    s->wall_heading_ok = 0u;\n}",
     "    s->wall_heading_ok = 0u;\n    s->i_n1 = 0.0f;\n}"),
    ("src/fz_step.c",
     "        fz_fpd_reset(&s->orientation);\n    }\n}",
     "        fz_fpd_reset(&s->orientation);\n        s->i_n1 = 0.0f;\n    }\n}"),
    ("src/fz_step.c",
     "        fz_fpd_step(&cfg->distance, &s->distance, in->d_hat_m - s->d_ref_m, dt, &tn1);\n",
     """        const float e_d = in->d_hat_m - s->d_ref_m;
        const float e_prev = s->distance.prev_e;
        const uint8_t had_prev = s->distance.has_prev;

        fz_fpd_step(&cfg->distance, &s->distance, e_d, dt, &tn1);
        if (had_prev && e_d <= FZ_INT_BAND_M && e_d >= -FZ_INT_BAND_M
            && (e_d - e_prev) <= FZ_INT_BAND_DE * dt && (e_d - e_prev) >= -FZ_INT_BAND_DE * dt) {
            s->i_n1 += FZ_INT_KI * cfg->period_s * e_d;
            if (s->i_n1 > FZ_INT_MAX_FWD) {
                s->i_n1 = FZ_INT_MAX_FWD;
            } else if (s->i_n1 < -FZ_INT_MAX) {
                s->i_n1 = -FZ_INT_MAX;
            }
        }
        tn1 += s->i_n1;
"""),
    ("src/fz_step.c",
     "        tn1 = s->cruise_thrust;\n",
     "        tn1 = s->cruise_thrust;\n        s->i_n1 = 0.0f;\n"),
    ("src/fz_step.c",
     "        fz_fpd_step(&cfg->distance, &s->distance, s->distance.prev_e, cfg->period_s, &tn1);\n",
     "        fz_fpd_step(&cfg->distance, &s->distance, s->distance.prev_e, cfg->period_s, &tn1);\n"
     "        if (FZ_INT_HOLD != 0) {\n            tn1 += s->i_n1;\n        }\n"),
    # FZ_PROTO_AVOID_HEADING: shipped since as lvs_status FZ_LVS_D_ONLY (README Deviations 19);
    # the constant is kept (no effect) so that the recorded PROTO_DEFS still parse
    ("src/fz_step.c",
     "    /* FZ_MODE_HOLD after hold_steps: T_N1 = 0 (a dead sensor ends here) */\n",
     "    else if (FZ_INT_HOLD == 2 && mode == (uint8_t)FZ_MODE_HOLD && s->distance.has_prev == FZ_SEEN_NEAR) {\n"
     "        tn1 = s->i_n1 < 0.0f ? s->i_n1 : 0.0f;\n    }\n"),
)


def patched_firmware() -> Path:
    """A copy of the firmware tree with PATCHES applied (one directory per patch and defines)."""
    src = cbind.firmware_dir()
    text = {}
    for rel, anchor, new in PATCHES:
        t = text.get(rel) or (src / rel).read_text()
        if t.count(anchor) != 1:
            raise SystemExit(f"{src / rel}: the prototype's anchor {anchor.strip()[:60]!r} is not there exactly once")
        text[rel] = t.replace(anchor, new.replace("@CONSTANTS@", CONSTANTS % "\n".join(DEFS)))
    key = hashlib.sha256(repr(sorted(text.items())).encode()).hexdigest()[:12]
    dst = cbind.cache_root() / "proto_integral" / key
    if not dst.exists():
        tmp = dst.with_name(key + ".tmp%d" % os.getpid())
        shutil.copytree(src, tmp, ignore=shutil.ignore_patterns("build", "*.o", "*.elf", "*.hex"))
        for rel, t in text.items():
            (tmp / rel).write_text(t)
        try:
            tmp.rename(dst)
        except OSError:
            shutil.rmtree(tmp)
    return dst


def paired(before: str, after: str) -> None:
    a, b = json.load(open(before)), json.load(open(after))
    s = np.array(a["seeds"])
    for c in a["metrics"]:
        if c not in b["metrics"]:
            continue
        ca = np.array(a["metrics"][c]["collided"], bool)
        cb = np.array(b["metrics"][c]["collided"], bool)
        ia, ib = (np.mean(x["metrics"][c]["in_band_5cm_20s"]) for x in (a, b))
        print(f"  {c:11s} collisions {ca.sum()} -> {cb.sum()}  new {s[cb & ~ca].tolist()}  fixed {s[ca & ~cb].tolist()}"
              f"  in band {100 * ia:.1f} -> {100 * ib:.1f} %")


def trust_split(cond: str, seed0: int, n: int) -> None:
    from fuzzygen.sim.scenario import simulate
    scn = load_scenario("campaign")
    c = stress.BY_NAME.get(cond)
    r = simulate(scn, [stress.stress_setup(c, s, scn.run) for s in range(seed0, seed0 + n)], kind="c")
    S, t = r.signals, r.t
    ib, td = np.asarray(r.metrics["in_band_5cm_20s"]), np.asarray(r.metrics["t_detect"])
    untrusted, over = np.full(n, np.nan), np.full(n, np.nan)
    for i in range(n):
        if np.isfinite(td[i]):
            late = t >= td[i] + 20.0
            v = S["valid"][i, late].astype(bool)
            if v.any():
                untrusted[i] = np.mean(S["psi_hat"][i, late][v] == 90.0)
                over[i] = np.mean(S["d_hat"][i, late][v] - S["d_true"][i, late][v])
    ok = np.isfinite(untrusted)
    for label, sel in (("psi trusted in >= half of the late valid frames", ok & (untrusted <= 0.5)),
                       ("psi untrusted in more than half", ok & (untrusted > 0.5))):
        out = sel & (ib == 0)
        print(f"  {label}: {sel.sum()} runs, in band {100 * np.mean(ib[sel]):.1f} %; out of band: {out.sum()}, "
              f"d_hat - d (run mean) median {1e3 * np.median(over[out]) if out.any() else np.nan:+.1f} mm")


if __name__ == "__main__":
    if sys.argv[1] == "--paired":
        paired(sys.argv[2], sys.argv[3])
        raise SystemExit(0)
    if ON:
        fw = patched_firmware()
        cbind.firmware_dir = lambda: fw
    if sys.argv[1] == "--cli":
        from fuzzygen.cli import main
        raise SystemExit(main(sys.argv[2:]))
    if sys.argv[1] == "--trust":
        trust_split(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
        raise SystemExit(0)
    stress.KEEP = stress.KEEP + ("final_error_m", "final_band_m")
    conds = [c for c in sys.argv[1].split(",") if c and c != "baseline"]
    n, seed, out = int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    scn = load_scenario("campaign")
    r = stress.run_stress(scn, conds, n=n, base_seed=seed, workers=2, batch=150, kind="c")
    print("integral action:", ("on " + " ".join(d.split(" ", 1)[1] for d in DEFS)) if ON else "off (shipped step)")
    print(r.report())
    for name, m in r.metrics.items():
        fe = m["final_error_m"][np.isfinite(m["final_error_m"])]
        q = np.percentile(fe, [5, 50, 95]) if fe.size else [np.nan] * 3
        print(f"  {name:11s} in band {100 * np.mean(m['in_band_5cm_20s']):5.1f} %  final error p5 {q[0]:+.3f} "
              f"median {q[1]:+.3f} p95 {q[2]:+.3f} m  collisions {int(np.sum(m['collided']))}")
    json.dump({"integral": ON, "defs": DEFS, "rows": r.rows(), "seeds": r.seeds.tolist(),
               "metrics": {k: {m: np.asarray(v).tolist() for m, v in d.items()} for k, d in r.metrics.items()}},
              open(out, "w"))
