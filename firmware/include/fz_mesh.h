/**
 * @file fz_mesh.h
 * @brief Lookup in crease-aligned triangle meshes sized by fuzzygen to an error tolerance.
 *
 * A mesh samples one controller output on a non-uniform tensor grid: nodes x_0 < ... <
 * x_(nx-1) along the error (columns) and y_0 < ... < y_(ny-1) along the rate (rows),
 * row-major data[j * nx + i] = surface(x_i, y_j). Each cell is split into two triangles
 * along one of its diagonals -- bit k (LSB first in byte k / 8) of diag for the row-major
 * cell k = j * (nx - 1) + i: 0 = main diagonal (s = t), 1 = anti-diagonal (s + t = 1), with
 * s, t the normalised position inside the cell -- and the value is the linear interpolation
 * in the triangle holding the point. fuzzygen puts the nodes on the membership-function grid,
 * its midlines and a symmetric refinement pattern, so the creases of the Mamdani surface lie
 * on triangle edges (docs/tables.md).
 *
 * Cell index per axis: with a map (2^mbits uint16 entries: the interval holding each bucket's
 * left edge) it is O(1): one bucket read and a forward scan of at most a few steps (fuzzygen
 * sizes the map for <= 2); with map == NULL, an O(log n) binary search.
 *
 * Order 2 (quadratic triangles): nx and ny are odd; an element is a 2 x 2 block of cells
 * (nodes 2i .. 2i + 2 along x), the inner nodes sit at the element's edge midpoints and
 * centre, and the value is the 6-node quadratic interpolation in the element's triangle
 * (vertex basis l(2l - 1), edge basis 4 l_i l_j in barycentric coordinates l). The axis
 * arrays (x_node / x_inv, x_start / x_recip / x_shift, maps) then describe the element
 * boundaries (nodes 0, 2, 4, ...), and diag has one bit per element.
 *
 * FZ_MESH_ORDER1_ONLY (a build option; the ATmega2560 image of make firmware sets it): the
 * lookups leave out the order-2 code (about 1 KB on AVR). Generated sources that hold an order-2
 * mesh refuse to compile with it (#error), so no build can read one as order 1.
 *
 * Edges and NaN: as fz_table.h -- inputs are clamped to the mesh (+-Inf gives the edge
 * value), NaN in either input gives 0. No heap, no libm. On AVR all arrays are FZ_PROGMEM.
 */
#ifndef FZ_MESH_H
#define FZ_MESH_H

#include <stdint.h>

/* No #include "fz_table.h" here: fz_table.h includes this header (a table of the scheme
 * "mesh" points at a mesh; mesh builds, FZ_TABLE_FORMAT = FZ_FORMAT_MESH_F32 / _Q15, make
 * fz_surface_t a mesh). */

#ifdef __cplusplus
extern "C" {
#endif

/** A float32 mesh. */
typedef struct {
    uint16_t nx;            /**< nodes along x (error), >= 2 */
    uint16_t ny;            /**< nodes along y (rate), >= 2 */
    uint8_t mbits_x;        /**< log2 of the x map size (unused without a map) */
    uint8_t mbits_y;
    uint8_t order;          /**< 1: linear triangles; 2: quadratic (6-node) triangles */
    float x_min;            /**< x_node[0] */
    float x_max;            /**< x_node[nx - 1] */
    float y_min;
    float y_max;
    float x_mscale;         /**< 2^mbits_x / (x_max - x_min): map buckets per input unit */
    float y_mscale;
    const float *x_node;    /**< nx node positions, strictly increasing */
    const float *x_inv;     /**< nx - 1 values 1 / (x_node[i + 1] - x_node[i]) */
    const float *y_node;
    const float *y_inv;
    const uint16_t *x_map;  /**< 2^mbits_x cells, or NULL for binary search */
    const uint16_t *y_map;
    const uint8_t *diag;    /**< (nx - 1) * (ny - 1) bits */
    const float *data;      /**< ny rows of nx values */
} fz_mesh_f32_t;

/**
 * A Q15 mesh. Inputs are Q15 on [-1, 1) as for fz_table_q15_t; with the biased count
 * u = x + 32768 (0 .. 65535 across the axis) interval i starts at x_start[i] (x_start[0] = 0,
 * the last interval ends at 65536) and the Q15 fraction inside it is
 * s = min((u - x_start[i]) * x_recip[i] >> x_shift[i], 32768), x_recip[i] = round(2^(x_shift[i]
 * + 15) / width), x_shift[i] = floor(log2(width)): one 16 x 16 -> 32-bit multiply, no division.
 * The triangle value is the barycentric sum of the biased corners
 * (A w_a + B w_b + D w_d + 2^14) >> 15 (weights in Q15 summing to 32768), exact in uint32.
 */
typedef struct {
    uint16_t nx;               /**< nodes along x */
    uint16_t ny;
    uint8_t mbits_x;           /**< log2 of the x map size */
    uint8_t mbits_y;
    uint8_t order;             /**< 1: linear triangles; 2: quadratic (6-node) triangles */
    float x_min;               /**< axis start, for fz_input_q15() */
    float x_max;
    float y_min;
    float y_max;
    float x_qscale;            /**< 65536 / (x_max - x_min) */
    float y_qscale;
    float out_lsb;             /**< output value of 1 LSB: out_span / 32768 */
    const uint16_t *x_start;   /**< nx - 1 interval starts (biased counts) */
    const uint16_t *x_recip;   /**< nx - 1 reciprocal widths */
    const uint8_t *x_shift;    /**< nx - 1 shifts */
    const uint16_t *y_start;
    const uint16_t *y_recip;
    const uint8_t *y_shift;
    const uint16_t *x_map;     /**< 2^mbits_x intervals, or NULL for binary search */
    const uint16_t *y_map;
    const uint8_t *diag;       /**< (nx - 1) * (ny - 1) bits */
    const int16_t *data;       /**< ny rows of nx Q15 values */
} fz_mesh_q15_t;

/**
 * Triangle interpolation in a float32 mesh.
 * @return the interpolated value; 0 if x or y is NaN
 */
float fz_mesh_lookup_f32(const fz_mesh_f32_t *m, float x, float y);

/**
 * Triangle interpolation in a Q15 mesh, integers only (fuzzygen.sizing.mesh_lookup_q15 is the
 * bit-exact Python mirror).
 * @param[in] x  error in Q15 (-32768 is x_min)
 * @param[in] y  rate in Q15
 * @return the interpolated value in Q15
 */
int16_t fz_mesh_lookup_q15(const fz_mesh_q15_t *m, int16_t x, int16_t y);

/** fz_mesh_lookup_f32 (for symmetry with fz_mesh_eval_q15). */
float fz_mesh_eval_f32(const fz_mesh_f32_t *m, float x, float y);

/**
 * Q15 mesh on normalised float inputs: quantise with fz_input_q15(), look up, scale by out_lsb.
 * @return the normalised output; 0 if x or y is NaN
 */
float fz_mesh_eval_q15(const fz_mesh_q15_t *m, float x, float y);

#ifdef __cplusplus
}
#endif

#endif /* FZ_MESH_H */
