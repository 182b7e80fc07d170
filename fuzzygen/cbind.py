"""cffi bindings over the firmware's C sources (the same files the MCU builds compile).

:func:`load` compiles the C core (``firmware/src``) plus one system's generated tables into
an extension module in a cache directory keyed by the hash of every source and flag, and
imports it. Two table formats can be built side by side: ``"f32"`` (FZ_FORMAT_F32) and
``"q15"`` (FZ_FORMAT_Q15: the Q15 tables and the float step that quantises its inputs).
There is no second implementation of anything here: the Python side only marshals.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import os
import sys
from pathlib import Path

from .errors import FuzzygenError

FORMATS = {"f32": 1, "q15": 2}

CORE_SOURCES = ("fz_table.c", "fz_mesh.c", "fz_mixer.c", "fz_step.c")

_CDEF = r"""
typedef struct { uint16_t nx; uint16_t ny; uint8_t mbits_x; uint8_t mbits_y; uint8_t order;
    float x_min; float x_max; float y_min; float y_max; float x_mscale; float y_mscale; const float *x_node; const float *x_inv;
    const float *y_node; const float *y_inv; const uint16_t *x_map; const uint16_t *y_map;
    const uint8_t *diag; const float *data; } fz_mesh_f32_t;
typedef struct { uint16_t start; uint16_t pmul; uint16_t off; uint16_t recip; } fz_mesh_seg_q15_t;
typedef struct { uint8_t fast; uint8_t x_mmul; uint8_t y_mmul; const uint8_t *x_map; const fz_mesh_seg_q15_t *x_seg;
    const uint8_t *y_map; const fz_mesh_seg_q15_t *y_seg; const int16_t *data;
    uint16_t nx; uint16_t ny; uint8_t mbits_x; uint8_t mbits_y; uint8_t order;
    float x_min; float x_max; float y_min; float y_max; float x_qscale; float y_qscale; float out_lsb;
    const uint8_t *diag; } fz_mesh_q15_t;
typedef struct { uint32_t x_cells; uint32_t y_cells; float x_min; float x_scale; float y_min; float y_scale;
                 const float *data; uint16_t nx; uint16_t ny; float x_max; float y_max;
                 const fz_mesh_f32_t *mesh; } fz_table_f32_t;
typedef struct { uint16_t nx; uint16_t ny; uint8_t shift_x; uint8_t shift_y; float x_min; float x_max;
                 float y_min; float y_max; float x_qscale; float y_qscale; float out_lsb;
                 const int16_t *data; const fz_mesh_q15_t *mesh; } fz_table_q15_t;
typedef %(surface)s fz_surface_t;
typedef struct { float min_us; float max_us; float neutral_us; float deadband_us;
                 float forward_modifier; float reverse_modifier; float zero_band; ...; } fz_pwm_config_t;
typedef struct { float k_e; float k_de; uint8_t n_out; float k_tau[2]; const fz_surface_t *surface[2];
                 ...; } fz_fpd_config_t;
typedef struct { float prev_e; uint8_t has_prev; ...; } fz_fpd_state_t;
typedef struct { float period_s; fz_fpd_config_t distance; fz_fpd_config_t orientation; fz_fpd_config_t depth;
                 fz_pwm_config_t pwm[3]; float detect_range_m; float d_ref_m; float psi_ref_deg;
                 float cruise_thrust; uint16_t hold_steps; ...; } fz_vehicle_config_t;
typedef struct { float d_hat_m; float psi_hat_deg; uint8_t lvs_status; float depth_m; float depth_ref_m;
                 float heading_deg; uint8_t imu_valid; ...; } fz_input_t;
typedef struct { uint16_t pulse_us[3]; float pulse[3]; float thrust[3]; float t_n1; float t_n2_rm;
                 float t_n2_lm; float t_z; float gain; uint8_t mode; ...; } fz_output_t;
typedef struct { fz_fpd_state_t distance; fz_fpd_state_t orientation; fz_fpd_state_t depth;
                 float d_ref_m; float psi_ref_deg; float cruise_thrust; uint16_t blind_steps; uint8_t mode;
                 fz_fpd_state_t heading; float heading_hold_deg; ...; } fz_state_t;
typedef enum { FZ_OK = 0, FZ_ERR_NULL = -1 } fz_status_t;
typedef enum { FZ_MODE_CRUISE = 0, FZ_MODE_AVOID = 1, FZ_MODE_HOLD = 2 } fz_mode_t;
enum { FZ_LVS_NO_FRAME = 0, FZ_LVS_NO_WALL = 1, FZ_LVS_D_ONLY = 2, FZ_LVS_D_PSI = 3 };

float fz_lookup_f32(const fz_table_f32_t *t, float x, float y);
int16_t fz_lookup_q15(const fz_table_q15_t *t, int16_t x, int16_t y);
int16_t fz_input_q15(float x, float lo, float hi, float qscale);
float fz_surface_eval(const fz_surface_t *s, float x, float y);
float fz_pwm_command(const fz_pwm_config_t *p, float thrust);
float fz_pwm_pulse(const fz_pwm_config_t *p, float thrust);
uint16_t fz_pwm_pulse_us(const fz_pwm_config_t *p, float thrust);
float fz_mix_desaturate(const fz_pwm_config_t *const pwm[], float thrust[], uint8_t n);
void fz_fpd_reset(fz_fpd_state_t *s);
void fz_fpd_step(const fz_fpd_config_t *c, fz_fpd_state_t *s, float e, float period_s, float out[]);
void fz_state_init(fz_state_t *s, const fz_vehicle_config_t *cfg);
void fz_forget_obstacle(fz_state_t *s);
fz_status_t fz_step(const fz_vehicle_config_t *cfg, fz_state_t *s, const fz_input_t *in, fz_output_t *out);
"""


#: The package directory; an installed wheel carries the firmware tree in ``_firmware``.
PACKAGE = Path(__file__).resolve().parent


def source_tree() -> Path | None:
    """The source checkout this package is imported from (editable install or ``python -m``
    in the tree), or None for an installed wheel."""
    root = PACKAGE.parent
    return root if (root / "pyproject.toml").is_file() and (root / "firmware" / "src").is_dir() else None


def firmware_dir() -> Path:
    """The firmware tree (C core, targets, shipped controller and its generated files).

    ``$FUZZYGEN_FIRMWARE`` if set; else ``fuzzygen/_firmware`` inside an installed wheel; else
    ``firmware/`` of the source checkout the package is imported from.
    """
    env = os.environ.get("FUZZYGEN_FIRMWARE")
    if env:
        candidates = [Path(env)]
    else:
        candidates = [PACKAGE / "_firmware"]
        if source_tree() is not None:
            candidates.insert(0, source_tree() / "firmware")
    for d in candidates:
        if (d / "src" / "fz_table.c").is_file():
            return d
    raise FuzzygenError("the C core was not found (neither in the installed package nor in a source "
                        "checkout); reinstall fuzzygen or set FUZZYGEN_FIRMWARE to a firmware/ tree",
                        file=str(candidates[0]))


def cache_root() -> Path:
    """Where compiled bindings, target images and generated files are cached.

    ``$FUZZYGEN_CACHE`` if set; else ``build/`` of the source checkout; else the user cache
    directory ``$XDG_CACHE_HOME/fuzzygen`` (``~/.cache/fuzzygen``). Never inside the installed
    package. Entries are keyed by the hash of their inputs, so one cache can be shared.
    """
    env = os.environ.get("FUZZYGEN_CACHE")
    if env:
        return Path(env).expanduser()
    tree = source_tree()
    if tree is not None:
        return tree / "build"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg and Path(xdg).is_absolute() else Path.home() / ".cache"
    return base / "fuzzygen"


def cache_dir() -> Path:
    """The compiled cffi modules: ``cache_root()/cffi``."""
    return cache_root() / "cffi"


def load(generated_c: str | Path, fmt: str = "f32", *, extra_cflags: tuple[str, ...] = (),
         extra_ldflags: tuple[str, ...] = (), tag: str = ""):
    """Build (if needed) and import the bindings of one generated ``<name>_tables.c``.

    Parameters
    ----------
    generated_c:
        Path of the generated tables source; its header must sit beside it.
    fmt:
        ``"f32"`` or ``"q15"``: the FZ_TABLE_FORMAT of the build.
    extra_cflags, extra_ldflags:
        For sanitizer builds.
    tag:
        Distinguishes builds with different flags in the module name.

    Returns
    -------
    (ffi, lib)
        ``lib.fzpy_<symbol>()`` returns the address of each generated table and of the
        vehicle configuration (``fzpy_fz_openrov_vehicle()``).
    """
    if fmt not in FORMATS:
        raise ValueError(f"fmt must be one of {sorted(FORMATS)}")
    fw = firmware_dir()
    gen = Path(generated_c).resolve()
    header = gen.with_name(gen.name.replace("_tables.c", "_tables.h"))
    prefix = gen.name[: -len("_tables.c")]
    sources = [fw / "src" / s for s in CORE_SOURCES] + [gen]
    surface = "fz_table_q15_t" if fmt == "q15" else "fz_table_f32_t"
    symbols = _generated_symbols(header)
    # cffi reads `extern const` objects by value; accessors give their addresses.
    cdef = _CDEF % {"surface": surface} + "".join(f"const {t} *fzpy_{n}(void);\n" for t, n in symbols)
    accessors = "".join(f"static const {t} *fzpy_{n}(void) {{ return &{n}; }}\n" for t, n in symbols)
    cflags = ["-std=c99", "-O2", f"-DFZ_TABLE_FORMAT={FORMATS[fmt]}", *extra_cflags]
    return build(f"_fz_{prefix}_{fmt}{('_' + tag) if tag else ''}", cdef,
                 f'#include "fz_step.h"\n#include "{header.name}"\n' + accessors, sources,
                 cflags=cflags, ldflags=extra_ldflags, include_dirs=[fw / "include", header.parent],
                 hash_files=[header, *sorted((fw / "include").glob("*.h"))], file=gen)


def build(name: str, cdef: str, source: str, sources, *, cflags, ldflags=(), include_dirs=(),
          hash_files=(), file: str | Path | None = None, what: str = "the C bindings"):
    """Compile (once) and import a cffi extension module; returns ``(ffi, lib)``.

    The module is cached in :func:`cache_dir` under ``<name>_<hash>``, the hash covering the
    cdef, the wrapper source, the flags, the Python version and the bytes of ``sources`` and
    ``hash_files`` (those that exist), so any change rebuilds. Processes that want the same
    module at once (test workers) build it once: one holds :func:`build_lock` and compiles, the
    others wait and load its file. Each build runs in a private directory and is renamed into
    place atomically, so a module file is never seen half written.
    """
    h = hashlib.sha256()
    for part in (cdef, source, " ".join(cflags), " ".join(ldflags), sys.version):
        h.update(part.encode())
    for p in [*sources, *hash_files]:
        p = Path(p)
        if p.exists():
            h.update(p.read_bytes())
    modname = f"{name}_{h.hexdigest()[:12]}"
    out = cache_dir()
    out.mkdir(parents=True, exist_ok=True)

    def cached():
        return sorted(out.glob(f"{modname}*.so")) + sorted(out.glob(f"{modname}*.pyd"))

    found = cached()
    if not found:
        with build_lock(out / f"{modname}.lock"):
            found = cached()    # built by another process while this one waited
            if not found:
                found = [_compile(modname, cdef, source, sources, cflags, ldflags, include_dirs, out, what, file)]
    spec = importlib.util.spec_from_file_location(modname, found[0])
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.ffi, mod.lib


@contextlib.contextmanager
def build_lock(path: Path):
    """An exclusive lock on ``path`` (created if missing) while the block runs: processes that
    want the same cache entry at once build it once; the others wait, then find it. Where
    ``fcntl`` is missing (not POSIX) the block runs unlocked: builds are still renamed into place
    atomically, only possibly done twice."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _compile(modname: str, cdef: str, source: str, sources, cflags, ldflags, include_dirs, out: Path,
             what: str, file) -> Path:
    """Compile one cffi module in a private directory and rename it into ``out``."""
    import shutil
    import tempfile

    from cffi import FFI

    ffi = FFI()
    ffi.cdef(cdef)
    ffi.set_source(modname, source, sources=[str(s) for s in sources],
                   include_dirs=[str(d) for d in include_dirs],
                   extra_compile_args=list(cflags), extra_link_args=list(ldflags))
    build_dir = tempfile.mkdtemp(prefix=f"{modname}.", dir=out)
    try:
        lib_path = ffi.compile(tmpdir=build_dir, verbose=False)
        target = out / Path(lib_path).name
        os.replace(lib_path, target)
    except Exception as exc:  # distutils/setuptools raise several types
        raise FuzzygenError(f"building {what} failed: {exc}", file=str(file) if file else None) from None
    finally:
        shutil.rmtree(build_dir, ignore_errors=True)
    return target


def _generated_symbols(header: Path) -> list[tuple[str, str]]:
    """``extern const T name;`` declarations of a generated header, in order."""
    import re

    try:
        text = header.read_text(encoding="utf-8")
    except OSError:
        raise FuzzygenError("generated header not found; run fuzzygen generate first", file=str(header)) from None
    return re.findall(r"^extern const (fz_\w+_t) (\w+);$", text, flags=re.M)
