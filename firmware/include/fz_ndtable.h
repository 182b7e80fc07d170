/**
 * @file fz_ndtable.h
 * Multilinear lookup in tables of 1 to 4 inputs (float32 and Q15), for controllers with other
 * than two inputs. Additive beside fz_table.h (the two-input lookups there stay the fast path).
 *
 * A table on d axes holds n[0] x ... x n[d-1] values with the first axis fastest:
 * value(i0, i1, i2, i3) = data[i0 + n0 * (i1 + n1 * (i2 + n2 * i3))]. Inputs outside an axis
 * are clamped to its ends; NaN in any input gives 0 (the float32 lookup).
 */
#ifndef FZ_NDTABLE_H
#define FZ_NDTABLE_H

#include <stdint.h>

#include "fz_table.h"

#ifdef __cplusplus
extern "C" {
#endif

#define FZ_ND_MAX_DIMS 4

/** A float32 table on 1 to 4 axes. */
typedef struct {
    uint8_t dims;                   /**< 1 .. FZ_ND_MAX_DIMS */
    uint16_t n[FZ_ND_MAX_DIMS];     /**< points per axis, >= 2 (unused axes: 1) */
    float lo[FZ_ND_MAX_DIMS];       /**< first grid value of each axis */
    float hi[FZ_ND_MAX_DIMS];       /**< last grid value */
    float scale[FZ_ND_MAX_DIMS];    /**< (n - 1) / (hi - lo) in float32: cells per input unit */
    const float *data;              /**< the values, first axis fastest */
} fz_ndtable_f32_t;

/** A Q15 table on 1 to 4 axes of n = 2^k + 1 points; Q15 inputs [-1, 1) cover each axis. */
typedef struct {
    uint8_t dims;                   /**< 1 .. FZ_ND_MAX_DIMS */
    uint16_t n[FZ_ND_MAX_DIMS];     /**< points per axis, 2^k + 1 with k >= 1 (unused axes: 1) */
    uint8_t shift[FZ_ND_MAX_DIMS];  /**< 16 - k: fraction bits per cell */
    const int16_t *data;            /**< Q15 values, first axis fastest (FZ_PROGMEM on AVR) */
} fz_ndtable_q15_t;

/**
 * Multilinear lookup in float32: per axis f = (clamp(x, lo, hi) - lo) * scale, cell
 * i = min(floor(f), n - 2), fraction t = f - i; then the 2^dims corner values are reduced
 * axis by axis (first axis first) with (1 - t) * a + t * b, one float32 rounding per operation.
 * Within fuzzygen.ndtable.f32_bound of the exact multilinear value of the table.
 */
float fz_ndlookup_f32(const fz_ndtable_f32_t *t, const float x[]);

/**
 * Multilinear lookup in Q15, integers only: with u = q + 32768, cell u >> shift and fraction
 * the low shift bits; the corners are reduced axis by axis on biased values,
 * (A (2^s - f) + B f + 2^(s-1)) >> s, so the result is within dims / 2 LSB of the exact
 * multilinear value of the Q15 table. fuzzygen.ndtable.lookup_q15 is its bit-exact mirror.
 */
int16_t fz_ndlookup_q15(const fz_ndtable_q15_t *t, const int16_t q[]);

#ifdef __cplusplus
}
#endif

#endif /* FZ_NDTABLE_H */
