"""Everything the target tests and the benchmark share: the system, both host builds, the tables,
the golden vectors and their expected results (computed once per process)."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import cbind, model
from .. import fixed
from . import host, vectors


@dataclass
class Golden:
    system: model.System
    fv: fixed.FixedVehicle
    generated_c: Path
    prefix: str
    surfaces: list[str]                 # C symbols of the tables, in FPD order
    q15: dict                           # symbol -> uniform array or sizing.MeshTableQ15
    f32: dict                           # symbol -> uniform array or sizing.MeshTableF32
    host_q15: tuple                     # (ffi, lib) with fz_step_q15
    host_f32: tuple                     # (ffi, lib) float32 tables
    vectors: list[vectors.Vector]
    fixed_results: list[dict]
    expected_q15: list[list[int]]       # 22 words per vector, Q15 builds
    expected_f32: list[list[int]]       # 22 words per vector, float32 builds (fixed words 0)
    probes: list[tuple[int, int, int]]

    def expected_lookup_q15(self) -> list[int]:
        return [fixed.lookup_q15(self.q15[self.surfaces[t]], x, y) for t, x, y in self.probes]

    def float_points(self) -> list[tuple[int, float, float]]:
        """The probes as float32 normalised inputs (for fz_lookup_f32), plus edge and outside points."""
        pts = [(t, float(np.float32(x / 32768)), float(np.float32(y / 32768))) for t, x, y in self.probes]
        pts += [(0, 1.0, 1.0), (1, -1.0, 1.0), (2, 1.5, -7.0), (3, float("inf"), float("-inf"))]
        return pts

    def expected_lookup_f32(self) -> list[int]:
        ffi, lib = self.host_f32
        return [vectors.f32_bits(lib.fz_lookup_f32(getattr(lib, f"fzpy_{self.surfaces[t]}")(), x, y))
                for t, x, y in self.float_points()]


@functools.lru_cache(maxsize=None)
def load(controller: str | None = None) -> Golden:
    """The golden context of a controller file (default: firmware/controllers/openrov.yaml)."""
    fw = cbind.firmware_dir()
    system = model.load_system(controller or fw / "controllers" / "openrov.yaml")
    fv = fixed.derive(system)
    from ..sil import generated_sources
    gen = generated_sources(system)
    prefix = system.name.lower()
    surfaces = [s for f in fv.fpds for s in f.surfaces]
    hq = host.load(gen, "q15")
    hf = cbind.load(gen, "f32")
    q15 = host.q15_tables(*hq, surfaces)
    f32 = host.f32_tables(*hf, surfaces)
    vs = vectors.golden_vectors(fv)
    fres = vectors.expected_fixed(fv, q15, vs)
    vehicle = f"fz_{prefix}_vehicle"
    exp_q = vectors.result_words(fres, vectors.HostFloat(*hq, vehicle).run(vs))
    exp_f = vectors.result_words(None, vectors.HostFloat(*hf, vehicle).run(vs))
    probes = vectors.probes([q15[s] for s in surfaces])
    return Golden(system, fv, Path(gen), prefix, surfaces, q15, f32, hq, hf, vs, fres, exp_q, exp_f, probes)
