/**
 * @file fz_ndtable.h
 * Multilinear lookup in tables of 1 to 4 inputs (float32 and Q15), for controllers with other
 * than two inputs. Additive beside fz_table.h (the two-input lookups there stay the fast path).
 *
 * A table on d axes holds n[0] x ... x n[d-1] values with the first axis fastest:
 * value(i0, i1, i2, i3) = data[i0 + n0 * (i1 + n1 * (i2 + n2 * i3))]. The axes are not uniform:
 * fuzzygen puts every membership-function breakpoint of an input on a node of its axis (where
 * the surface has its corners) and subdivides the intervals between them
 * (fuzzygen.ndtable.axis_counts). The cell of an input is found by a binary search over the
 * axis (<= ceil(log2(n - 1)) comparisons). Inputs outside an axis are clamped to its ends; NaN
 * in any input gives 0 (the float32 lookup).
 */
#ifndef FZ_NDTABLE_H
#define FZ_NDTABLE_H

#include <stdint.h>

#include "fz_table.h"

#ifdef __cplusplus
extern "C" {
#endif

#define FZ_ND_MAX_DIMS 4

/** A float32 table on 1 to 4 non-uniform axes. */
typedef struct {
    uint8_t dims;                        /**< 1 .. FZ_ND_MAX_DIMS */
    uint16_t n[FZ_ND_MAX_DIMS];          /**< nodes per axis, >= 2 (unused axes: 1) */
    const float *node[FZ_ND_MAX_DIMS];   /**< n[k] increasing node positions (FZ_PROGMEM on AVR) */
    const float *inv[FZ_ND_MAX_DIMS];    /**< n[k] - 1 values 1 / (node[i + 1] - node[i]) */
    const float *data;                   /**< the values, first axis fastest */
} fz_ndtable_f32_t;

/** A Q15 table on 1 to 4 non-uniform axes; Q15 inputs [-1, 1) cover each axis, u = q + 32768
 *  counts the position on it in [0, 65536) and the last node is at u = 65536. */
typedef struct {
    uint8_t dims;                        /**< 1 .. FZ_ND_MAX_DIMS */
    uint16_t n[FZ_ND_MAX_DIMS];          /**< nodes per axis, >= 2 (unused axes: 1) */
    const uint16_t *start[FZ_ND_MAX_DIMS]; /**< n[k] - 1 cell starts in counts of u, increasing, start[0] = 0 */
    const uint32_t *recip[FZ_ND_MAX_DIMS]; /**< per cell round(2^31 / width in counts) */
    const int16_t *data;                 /**< Q15 values, first axis fastest (FZ_PROGMEM on AVR) */
} fz_ndtable_q15_t;

/**
 * Multilinear lookup in float32: per axis x is clamped to [node[0], node[n - 1]], the cell i is
 * the last with node[i] <= x (at most n - 2), t = min((x - node[i]) * inv[i], 1); then the 2^dims
 * corner values are reduced axis by axis (first axis first) with (1 - t) * a + t * b.
 * Within fuzzygen.ndtable.f32_rho of the exact multilinear value of the table on its nodes.
 */
float fz_ndlookup_f32(const fz_ndtable_f32_t *t, const float x[]);

/**
 * Multilinear lookup in Q15, integers only: with u = q + 32768 the cell i is the last with
 * start[i] <= u, its fraction F = ((u - start[i]) * recip[i]) >> 16 (15 bits, within 1.5 counts of
 * the exact one), and the corners are reduced axis by axis on biased values,
 * (A (32768 - F) + B F + 16384) >> 15. fuzzygen.ndtable.lookup_q15 is its bit-exact mirror;
 * fuzzygen.ndtable.q15_rho bounds what it adds to the exact multilinear value of the Q15 table.
 */
int16_t fz_ndlookup_q15(const fz_ndtable_q15_t *t, const int16_t q[]);

#ifdef __cplusplus
}
#endif

#endif /* FZ_NDTABLE_H */
