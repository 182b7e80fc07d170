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
 * Cell index per axis: with a map (2^mbits entries: the interval holding each bucket's left
 * edge; uint16 for float32 meshes, uint8 for Q15 ones) it is O(1): one bucket read and a forward
 * scan of at most a few steps (fuzzygen sizes the float32 map for <= 2, the Q15 one for none
 * where that costs <= 10 bits); with map == NULL, an O(log n) binary search.
 *
 * Order 2 (quadratic triangles): nx and ny are odd; an element is a 2 x 2 block of cells
 * (nodes 2i .. 2i + 2 along x), the inner nodes sit at the element's edge midpoints and
 * centre, and the value is the 6-node quadratic interpolation in the element's triangle
 * (vertex basis l(2l - 1), edge basis 4 l_i l_j in barycentric coordinates l). The axis
 * arrays (x_node / x_inv, x_seg, maps) then describe the element
 * boundaries (nodes 0, 2, 4, ...), and diag has one bit per element.
 *
 * FZ_MESH_ORDER1_ONLY (a build option; the ATmega2560 image of make firmware sets it): the
 * lookups leave out the order-2 code (about 1 KB on AVR). Generated sources that hold an order-2
 * mesh refuse to compile with it (#error), so no build can read one as order 1.
 *
 * FZ_MESH_FAST_ONLY (a build option; make firmware, fuzzygen.targets.build and the Arduino
 * library's fz_options.h set it when every generated Q15 mesh has the fast flag): on AVR cores
 * with MUL the portable-C Q15 mesh lookup is left out (about 1.4 KB; the assembly then does not
 * test the flag, so a hand-made mesh without it must not be passed), elsewhere (and with FZ_NO_ASM) the C keeps only the fast
 * meshes' path (one map read per axis, the separable diagonal, order 1). Generated sources that
 * hold a mesh without the flag refuse to compile with it (#error).
 *
 * Edges and NaN: as fz_table.h -- inputs are clamped to the mesh (+-Inf gives the edge
 * value), NaN in either input gives 0. No heap, no libm. On AVR all arrays are FZ_PROGMEM.
 */
#ifndef FZ_MESH_H
#define FZ_MESH_H

#include <stdint.h>

#include "fz_options.h"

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
 * One interval of a Q15 mesh axis (layout since table ABI 4: the fields a lookup needs, side by side, so one
 * pointer walks them). With the biased count u = q + 32768 (0 .. 65535 across the axis) the
 * interval holds start <= u < the next interval's start (65536 after the last), and the Q15
 * fraction inside it is, with d = u - start, d' = (uint16_t)(d * (pmul & 0x7FFF)):
 * s = d' when bit 15 of pmul is clear (a power-of-two width: recip = 32768), else
 * s = min((d' * recip) >> 15, 32768). pmul & 0x7FFF = 2^(15 - shift) mod 2^15 and recip =
 * round(2^(shift + 15) / width) with shift = floor(log2(width)), so s = min((d * recip) >> shift,
 * 32768): one 16 x 16 -> 32-bit multiply, no division (fuzzygen.sizing.mesh_lookup_q15). The
 * one interval of a 2-node axis (width 65536, shift 16) is stored as pmul = 0x8001, recip = 16384.
 * off: bit 15 is the axis's half of the diagonal bit (see fz_mesh_q15_t.diag); bits 0 .. 14
 * are, for the assembly of order-1 meshes (fz_mesh_q15_t.fast), the data offset of the
 * interval's first node: i along x, j * nx along y (0 where fast is 0).
 */
typedef struct {
    uint16_t start;
    uint16_t pmul;
    uint16_t off;
    uint16_t recip;
} fz_mesh_seg_q15_t;

/** fz_mesh_q15_t.fast: the order-1 fast path applies (bit 7); the x / y map has > 8 bits */
#define FZ_MESH_FAST 0x80u
#define FZ_MESH_FAST_XWIDE 0x01u
#define FZ_MESH_FAST_YWIDE 0x02u

/**
 * A Q15 mesh (layout since table ABI 4). Inputs are Q15 on [-1, 1) as for fz_table_q15_t; interval i of an
 * axis is x_seg[i] (fz_mesh_seg_q15_t); the map (2^mbits uint8 entries: the interval holding each
 * bucket u >> (16 - mbits)) finds it in O(1): fuzzygen chooses mbits so that no bucket holds a
 * breakpoint inside it where that costs <= 10 bits (then no scan step follows), else the lookup
 * scans forward; map == NULL (axes of more than 256 intervals): binary search.
 * The diagonal of cell (i, j) is diag's bit when diag != NULL, else (x_seg[i].off ^
 * y_seg[j].off) >> 15 (the union-jack pattern fuzzygen builds is separable: anti-diagonal where
 * exactly one of the cell's halves along x and along y is the upper one).
 * The triangle value is the barycentric sum of the biased corners
 * (A w_a + B w_b + D w_d + 2^14) >> 15 (weights in Q15 summing to 32768), exact in uint32.
 * fast (bit 7) tells the AVR assembly that the mesh is order 1, has both maps without scan steps,
 * no diag array, nx <= 256, nx * ny <= 32768 and off filled in; the first fields are the ones it
 * reads, at offsets fz_mesh.c checks.
 */
typedef struct {
    uint8_t fast;                   /**< FZ_MESH_FAST | FZ_MESH_FAST_XWIDE / _YWIDE, or 0 */
    uint8_t x_mmul;                 /**< for fast: 2^(mbits_x - 1) (mbits_x <= 8) or 2^(mbits_x - 8) */
    uint8_t y_mmul;
    const uint8_t *x_map;           /**< 2^mbits_x intervals, or NULL for binary search */
    const fz_mesh_seg_q15_t *x_seg; /**< nx - 1 intervals (order 2: (nx - 1) / 2 elements) */
    const uint8_t *y_map;
    const fz_mesh_seg_q15_t *y_seg;
    const int16_t *data;            /**< ny rows of nx Q15 values */
    uint16_t nx;                    /**< nodes along x */
    uint16_t ny;
    uint8_t mbits_x;                /**< log2 of the x map size */
    uint8_t mbits_y;
    uint8_t order;                  /**< 1: linear triangles; 2: quadratic (6-node) triangles */
    float x_min;                    /**< axis start, for fz_input_q15() */
    float x_max;
    float y_min;
    float y_max;
    float x_qscale;                 /**< 65536 / (x_max - x_min) */
    float y_qscale;
    float out_lsb;                  /**< output value of 1 LSB: out_span / 32768 */
    const uint8_t *diag;            /**< NULL (separable: the off bits), or one bit per cell / element */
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
