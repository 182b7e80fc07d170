"""The C core on the host through cffi, with the fixed-point step (``fz_step_q15``) included.

:func:`load` builds the same sources as :func:`fuzzygen.cbind.load` plus ``fz_step_q15.c`` and
the generated ``<name>_q15.c`` (Q15 builds), and exposes the generated tables and both vehicle
configurations. :class:`HostFixed` wraps ``fz_step_q15`` with the interface of
:class:`fuzzygen.fixed.FixedStep`; :func:`q15_tables` reads the Q15 tables back from the
C build (the tables the C actually uses) for the Python mirror.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import cbind

_CDEF_Q15 = r"""
typedef struct { int16_t lo; int16_t hi; uint16_t pre; uint16_t mul; int32_t add; ...; } fz_q15_scale_t;
typedef struct { fz_q15_scale_t e; fz_q15_scale_t de; uint8_t n_out; uint16_t k_tau[2];
                 const fz_table_q15_t *surface[2]; ...; } fz_fpd_q15_config_t;
typedef struct { uint16_t modifier[2]; uint16_t zero_band[2]; int32_t base[2]; uint16_t span[2];
                 int32_t neutral; ...; } fz_pwm_q15_t;
typedef struct { fz_fpd_q15_config_t distance; fz_fpd_q15_config_t orientation; fz_fpd_q15_config_t depth;
                 fz_pwm_q15_t pwm[3]; int32_t detect_range; int32_t d_ref; int32_t psi_ref;
                 int16_t cruise_thrust; uint16_t hold_steps; ...; } fz_vehicle_q15_t;
typedef struct { int32_t d_hat; int32_t psi_hat; int32_t depth; int32_t depth_ref; uint8_t lvs_status;
                 uint8_t depth_valid; uint8_t imu_valid; int32_t heading; ...; } fz_input_q15_t;
typedef struct { uint16_t pulse_us[3]; uint16_t command[3]; int16_t t_n1; int16_t t_n2_rm; int16_t t_n2_lm;
                 int16_t t_z; uint8_t mode; ...; } fz_output_q15_t;
typedef struct { int32_t prev_e; uint8_t has_prev; ...; } fz_fpd_q15_state_t;
typedef struct { fz_fpd_q15_state_t distance; fz_fpd_q15_state_t orientation; fz_fpd_q15_state_t depth;
                 int32_t d_ref; int32_t psi_ref; int16_t cruise_thrust; uint16_t blind_steps; uint8_t mode;
                 fz_fpd_q15_state_t heading; int32_t heading_hold; ...; } fz_state_q15_t;
int16_t fz_q15_scale(const fz_q15_scale_t *s, int32_t v);
void fz_state_q15_init(fz_state_q15_t *s, const fz_vehicle_q15_t *cfg);
void fz_forget_obstacle_q15(fz_state_q15_t *s);
fz_status_t fz_step_q15(const fz_vehicle_q15_t *cfg, fz_state_q15_t *s, const fz_input_q15_t *in,
                        fz_output_q15_t *out);
const fz_vehicle_q15_t *fzpy_vehicle_q15(void);
"""

SOURCES = cbind.CORE_SOURCES + ("fz_step_q15.c",)


def load(generated_c: str | Path, fmt: str = "q15", *, extra_cflags: tuple[str, ...] = (), tag: str = ""):
    """Build (once, cached by content hash) and import the bindings; returns ``(ffi, lib)``.

    Q15 builds also compile ``<name>_q15.c`` and expose ``lib.fzpy_vehicle_q15()``.
    ``lib.fzpy_<symbol>()`` gives the address of every generated table and of the float
    vehicle configuration, as in :func:`fuzzygen.cbind.load`.
    """
    if fmt not in cbind.FORMATS:
        raise ValueError(f"fmt must be one of {sorted(cbind.FORMATS)}")
    fw = cbind.firmware_dir()
    gen = Path(generated_c).resolve()
    prefix = gen.name[: -len("_tables.c")]
    header = gen.with_name(f"{prefix}_tables.h")
    q15_c = gen.with_name(f"{prefix}_q15.c")
    sources = [fw / "src" / s for s in SOURCES] + [gen] + ([q15_c] if fmt == "q15" else [])
    surface = "fz_table_q15_t" if fmt == "q15" else "fz_table_f32_t"
    symbols = cbind._generated_symbols(header)
    cdef = cbind._CDEF % {"surface": surface} + (_CDEF_Q15 if fmt == "q15" else "")
    cdef += "".join(f"const {t} *fzpy_{n}(void);\n" for t, n in symbols)
    src = f'#include "fz_step.h"\n#include "{header.name}"\n'
    src += "".join(f"static const {t} *fzpy_{n}(void) {{ return &{n}; }}\n" for t, n in symbols)
    if fmt == "q15":
        src += (f'#include "{prefix}_q15.h"\n'
                f"static const fz_vehicle_q15_t *fzpy_vehicle_q15(void) {{ return &fz_{prefix}_vehicle_q15; }}\n")
    cflags = ["-std=c99", "-O2", f"-DFZ_TABLE_FORMAT={cbind.FORMATS[fmt]}", *extra_cflags]
    return cbind.build(f"_fzt_{prefix}_{fmt}{('_' + tag) if tag else ''}", cdef, src, sources, cflags=cflags,
                       include_dirs=[fw / "include", header.parent], file=gen,
                       hash_files=[header, gen.with_name(f"{prefix}_q15.h"),
                                   *sorted((fw / "include").glob("*.h"))])


def _array(ffi, ptr, n: int, dtype) -> np.ndarray:
    return np.frombuffer(ffi.buffer(ptr, n * np.dtype(dtype).itemsize), dtype=dtype).copy()


def _cells(m) -> tuple[int, int]:
    """Cells (order 1) or elements (order 2) of a mesh struct along x and y."""
    return (m.nx - 1) // m.order, (m.ny - 1) // m.order


def _diag(ffi, m) -> np.ndarray:
    cx, cy = _cells(m)
    bits = np.unpackbits(_array(ffi, m.diag, (cx * cy + 7) // 8, np.uint8), bitorder="little")
    return bits[:cx * cy].reshape(cy, cx).astype(bool)


def _q15_axis_of(ffi, seg, mp, mbits: int, n: int) -> "sizing.Q15Axis":
    """The Q15Axis of n interval records (``fz_mesh_seg_q15_t``) and a uint8 map (or NULL)."""
    from .. import sizing

    rec = _array(ffi, ffi.cast("uint16_t *", seg), 4 * n, np.uint16).reshape(n, 4)
    start, pmul, recip = rec[:, 0], rec[:, 1].astype(np.int64), rec[:, 3]
    p = pmul & 0x7FFF
    shift = np.where(p == 0, 0, 15 - np.log2(np.maximum(p, 1)).astype(np.int64)).astype(np.uint8)
    if mp != ffi.NULL:
        mv = _array(ffi, mp, 1 << mbits, np.uint8).astype(np.uint16)
    else:   # binary search in the C: the map the mirror uses is the exact one
        edges = np.arange(1 << mbits, dtype=np.int64) << (16 - mbits)
        mv = (np.searchsorted(start.astype(np.int64), edges, side="right") - 1).astype(np.uint16)
    return sizing.Q15Axis(start.copy(), recip.copy(), shift, mv, int(mbits))


def _q15_diag(ffi, m) -> np.ndarray:
    """The diagonal bits of a Q15 mesh: its bitmap, or the separable halves of the records."""
    if m.diag != ffi.NULL:
        return _diag(ffi, m)
    cx, cy = _cells(m)
    hx = _array(ffi, ffi.cast("uint16_t *", m.x_seg), 4 * cx, np.uint16).reshape(cx, 4)[:, 2] >> 15
    hy = _array(ffi, ffi.cast("uint16_t *", m.y_seg), 4 * cy, np.uint16).reshape(cy, 4)[:, 2] >> 15
    return (hx[None, :] != hy[:, None])


def mesh_q15(ffi, m) -> "sizing.MeshTableQ15":
    """A ``fz_mesh_q15_t`` of a build as :class:`fuzzygen.sizing.MeshTableQ15`."""
    from .. import sizing

    cx, cy = _cells(m)
    axes = [_q15_axis_of(ffi, m.x_seg, m.x_map, m.mbits_x, cx), _q15_axis_of(ffi, m.y_seg, m.y_map, m.mbits_y, cy)]
    data = _array(ffi, m.data, m.nx * m.ny, np.int16).reshape(m.ny, m.nx)
    return sizing.MeshTableQ15(axes[0], axes[1], _q15_diag(ffi, m), data, int(m.order))


def mesh_f32(ffi, m) -> "sizing.MeshTableF32":
    """A ``fz_mesh_f32_t`` of a build as :class:`fuzzygen.sizing.MeshTableF32`."""
    from .. import sizing

    data = _array(ffi, m.data, m.nx * m.ny, np.float32).reshape(m.ny, m.nx)
    return sizing.MeshTableF32(_array(ffi, m.x_node, m.nx, np.float32), _array(ffi, m.y_node, m.ny, np.float32),
                               _diag(ffi, m), data, int(m.order))


def q15_tables(ffi, lib, symbols) -> dict:
    """The Q15 tables of a Q15 build, ``{symbol: array (ny, nx)}`` for a uniform table and
    :class:`fuzzygen.sizing.MeshTableQ15` for one of the scheme "mesh"."""
    out = {}
    for s in symbols:
        t = getattr(lib, f"fzpy_{s}")()
        if t.mesh != ffi.NULL:
            out[s] = mesh_q15(ffi, t.mesh)
        else:
            out[s] = np.frombuffer(ffi.buffer(t.data, 2 * t.nx * t.ny), dtype=np.int16).reshape(t.ny, t.nx).copy()
    return out


def f32_tables(ffi, lib, symbols) -> dict:
    """The float32 tables of a float32 build (arrays, or :class:`fuzzygen.sizing.MeshTableF32`)."""
    out = {}
    for s in symbols:
        t = getattr(lib, f"fzpy_{s}")()
        if t.mesh != ffi.NULL:
            out[s] = mesh_f32(ffi, t.mesh)
        else:
            out[s] = np.frombuffer(ffi.buffer(t.data, 4 * t.nx * t.ny), dtype=np.float32).reshape(t.ny, t.nx).copy()
    return out


class HostFixed:
    """``fz_step_q15`` on the host, with the step() interface of :class:`~fuzzygen.fixed.FixedStep`."""

    def __init__(self, ffi, lib) -> None:
        self.ffi, self.lib = ffi, lib
        self.cfg = lib.fzpy_vehicle_q15()
        self.state = ffi.new("fz_state_q15_t *")
        self._in = ffi.new("fz_input_q15_t *")
        self._out = ffi.new("fz_output_q15_t *")
        self.reset()

    def reset(self) -> None:
        self.lib.fz_state_q15_init(self.state, self.cfg)

    def step(self, d_hat: int, psi_hat: int, depth: int, depth_ref: int, lvs_status: int = 3,
             depth_valid: bool = True, imu_valid: bool = False, heading: int = 0) -> dict:
        i, o = self._in, self._out
        i.d_hat, i.psi_hat, i.depth, i.depth_ref = d_hat, psi_hat, depth, depth_ref
        i.lvs_status, i.depth_valid = int(lvs_status) & 0xFF, 1 if depth_valid else 0
        i.imu_valid, i.heading = 1 if imu_valid else 0, heading
        if self.lib.fz_step_q15(self.cfg, self.state, i, o) != 0:
            raise RuntimeError("fz_step_q15 failed")
        return {"pulse_us": tuple(o.pulse_us), "command": tuple(o.command), "t_n1": o.t_n1, "t_n2_rm": o.t_n2_rm,
                "t_n2_lm": o.t_n2_lm, "t_z": o.t_z, "mode": o.mode}
