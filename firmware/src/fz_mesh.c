/* Triangle-mesh lookup: see fz_mesh.h for the layout and the edge semantics. */
#include "fz_mesh.h"

#include <stddef.h>

#include "fz_table.h"

#if defined(__AVR__)
#define FZ_MESH_READ_U16(p) ((uint16_t)pgm_read_word(p))
#define FZ_MESH_READ_U8(p) ((uint8_t)pgm_read_byte(p))
#else
#define FZ_MESH_READ_U16(p) (*(p))
#define FZ_MESH_READ_U8(p) (*(p))
#endif

static float fz_mesh_clampf(float v, float lo, float hi)
{
    if (v < lo) {
        return lo;
    }
    if (v > hi) {
        return hi;
    }
    return v;
}

/* Interval i (0 .. n - 2) with node[i] <= x, x already clamped to [node[0], node[n-1]]. */
static uint16_t fz_mesh_cell_f32(const float *node, uint16_t n, const uint16_t *map, uint8_t mbits,
                                 float lo, float mscale, float x)
{
    uint16_t last = (uint16_t)(n - 2u);

    if (map != NULL) {
        uint16_t nb = (uint16_t)(1u << mbits);
        float fb = (x - lo) * mscale; /* >= 0 */
        uint16_t b = (fb >= (float)nb) ? (uint16_t)(nb - 1u) : (uint16_t)fb;
        uint16_t i = FZ_MESH_READ_U16(&map[b]);
        while (i < last && x >= FZ_READ_F32(&node[i + 1u])) {
            ++i;
        }
        while (i > 0u && x < FZ_READ_F32(&node[i])) { /* float rounding at a bucket edge */
            --i;
        }
        return i;
    } else {
        uint16_t a = 0u;
        uint16_t z = last;
        while (a < z) { /* largest i in [a, z] with node[i] <= x */
            uint16_t mid = (uint16_t)((uint16_t)(a + z + 1u) >> 1);
            if (FZ_READ_F32(&node[mid]) <= x) {
                a = mid;
            } else {
                z = (uint16_t)(mid - 1u);
            }
        }
        return a;
    }
}

static uint8_t fz_mesh_bit(const uint8_t *diag, uint32_t k)
{
    uint8_t byte = FZ_MESH_READ_U8(&diag[k >> 3]);

    return (uint8_t)((uint8_t)(byte >> (uint8_t)(k & 7u)) & (uint8_t)1u);
}

/* Cells (order 1) or elements (order 2) along an axis of n nodes. */
static uint16_t fz_mesh_ncell(uint16_t n, uint8_t order)
{
    return (order == 2u) ? (uint16_t)((uint16_t)(n - 1u) >> 1) : (uint16_t)(n - 1u);
}

#if !defined(FZ_MESH_ORDER1_ONLY)
/*
 * The four triangles of an order-2 element (0/1: main diagonal, s >= t / s < t; 2/3: anti-
 * diagonal, s + t <= 1 / > 1): node offsets (di, dj) from the element's first node of the
 * vertices v1, v2, v3 and the edge midpoints m12, m23, m13.
 */
static const uint8_t fz_mesh_p2_off[4][6][2] = {
    {{0u, 0u}, {2u, 0u}, {2u, 2u}, {1u, 0u}, {2u, 1u}, {1u, 1u}},
    {{0u, 0u}, {0u, 2u}, {2u, 2u}, {0u, 1u}, {1u, 2u}, {1u, 1u}},
    {{0u, 0u}, {2u, 0u}, {0u, 2u}, {1u, 0u}, {1u, 1u}, {0u, 1u}},
    {{2u, 2u}, {2u, 0u}, {0u, 2u}, {2u, 1u}, {1u, 1u}, {1u, 2u}},
};

static uint32_t fz_mesh_p2_node(uint32_t k0, uint16_t nx, uint8_t tri, uint8_t n)
{
    return k0 + (uint32_t)fz_mesh_p2_off[tri][n][1] * nx + fz_mesh_p2_off[tri][n][0];
}

static float fz_mesh_p2_f32(const float *data, uint16_t nx, uint16_t i, uint16_t j, float s, float t,
                            uint8_t anti)
{
    uint32_t k0 = (uint32_t)(2u * (uint32_t)j) * nx + 2u * (uint32_t)i;
    uint8_t tri;
    float l1;
    float l2;
    float l3;
    float v[6];
    uint8_t n;

    if (anti == 0u) {
        tri = (uint8_t)((s >= t) ? 0u : 1u);
    } else {
        tri = (uint8_t)((s + t <= 1.0f) ? 2u : 3u);
    }
    switch (tri) {
    case 0u: l1 = 1.0f - s; l2 = s - t; l3 = t; break;
    case 1u: l1 = 1.0f - t; l2 = t - s; l3 = s; break;
    case 2u: l1 = 1.0f - s - t; l2 = s; l3 = t; break;
    default: l1 = s + t - 1.0f; l2 = 1.0f - t; l3 = 1.0f - s; break;
    }
    for (n = 0u; n < 6u; ++n) {
        v[n] = FZ_READ_F32(&data[fz_mesh_p2_node(k0, nx, tri, n)]);
    }
    return v[0] * l1 * (2.0f * l1 - 1.0f) + v[1] * l2 * (2.0f * l2 - 1.0f) + v[2] * l3 * (2.0f * l3 - 1.0f)
           + 4.0f * (v[3] * l1 * l2 + v[4] * l2 * l3 + v[5] * l1 * l3);
}

#if !defined(FZ_MESH_FAST_ONLY)
static uint8_t fz_mesh_p2_tri(uint8_t anti, uint32_t s, uint32_t t, uint32_t one)
{
    if (anti == 0u) {
        return (uint8_t)((s >= t) ? 0u : 1u);
    }
    return (uint8_t)((s + t <= one) ? 2u : 3u);
}

/*
 * Order-2 Q15: barycentric l in Q15 (sum 32768); vertex weights (l^2 >> 14) - l, edge weights
 * (l_i l_j) >> 13, the last one set so the six sum to exactly 32768. The weighted sum of the
 * int16 corners is bounded by the Lebesgue constant 5/3 of the quadratic triangle
 * (|acc| < 1.8e9 < 2^31); it is rounded half up without signed shifts and saturated to int16.
 */
static int16_t fz_mesh_p2_q15(const int16_t *data, uint16_t nx, uint16_t i, uint16_t j, uint16_t s,
                              uint16_t t, uint8_t anti)
{
    const uint32_t one = 32768u;
    uint32_t k0 = (uint32_t)(2u * (uint32_t)j) * nx + 2u * (uint32_t)i;
    uint8_t tri = fz_mesh_p2_tri(anti, s, t, one);
    uint32_t l1;
    uint32_t l2;
    uint32_t l3;
    int32_t w[6];
    int32_t v[6];
    int32_t acc;
    uint32_t u;
    uint8_t n;

    switch (tri) {
    case 0u: l1 = one - s; l2 = (uint32_t)(s - t); l3 = t; break;
    case 1u: l1 = one - t; l2 = (uint32_t)(t - s); l3 = s; break;
    case 2u: l1 = one - s - t; l2 = s; l3 = t; break;
    default: l1 = (uint32_t)s + t - one; l2 = one - t; l3 = one - s; break;
    }
    w[0] = (int32_t)((l1 * l1) >> 14) - (int32_t)l1;
    w[1] = (int32_t)((l2 * l2) >> 14) - (int32_t)l2;
    w[2] = (int32_t)((l3 * l3) >> 14) - (int32_t)l3;
    w[3] = (int32_t)((l1 * l2) >> 13);
    w[4] = (int32_t)((l2 * l3) >> 13);
    w[5] = (int32_t)one - (w[0] + w[1] + w[2] + w[3] + w[4]);
    for (n = 0u; n < 6u; ++n) {
        v[n] = (int32_t)FZ_READ_Q15(&data[fz_mesh_p2_node(k0, nx, tri, n)]);
    }
    acc = w[0] * v[0] + w[1] * v[1] + w[2] * v[2] + w[3] * v[3] + w[4] * v[4] + w[5] * v[5];
    /* floor(acc / 2^15 + 1/2) without shifting a negative value, saturated to int16 */
    if (acc >= 0) {
        u = ((uint32_t)acc + (one >> 1)) >> 15;
        return (int16_t)((u > 32767u) ? 32767 : (int32_t)u);
    }
    u = ((uint32_t)(-acc) + (one >> 1) - 1u) >> 15;
    return (int16_t)((u > 32768u) ? -32768 : -(int32_t)u);
}
#endif /* !FZ_MESH_FAST_ONLY */
#endif /* !FZ_MESH_ORDER1_ONLY */

float fz_mesh_lookup_f32(const fz_mesh_f32_t *m, float x, float y)
{
    uint16_t i;
    uint16_t j;
    uint32_t k;
    float s;
    float t;
    float a;
    float b;
    float c;
    float d;

    if (FZ_ISNAN(x) || FZ_ISNAN(y)) {
        return 0.0f;
    }
    x = fz_mesh_clampf(x, m->x_min, m->x_max);
    y = fz_mesh_clampf(y, m->y_min, m->y_max);
    i = fz_mesh_cell_f32(m->x_node, (uint16_t)(fz_mesh_ncell(m->nx, m->order) + 1u), m->x_map, m->mbits_x,
                         m->x_min, m->x_mscale, x);
    j = fz_mesh_cell_f32(m->y_node, (uint16_t)(fz_mesh_ncell(m->ny, m->order) + 1u), m->y_map, m->mbits_y,
                         m->y_min, m->y_mscale, y);
    s = fz_mesh_clampf((x - FZ_READ_F32(&m->x_node[i])) * FZ_READ_F32(&m->x_inv[i]), 0.0f, 1.0f);
    t = fz_mesh_clampf((y - FZ_READ_F32(&m->y_node[j])) * FZ_READ_F32(&m->y_inv[j]), 0.0f, 1.0f);
#if !defined(FZ_MESH_ORDER1_ONLY)
    if (m->order == 2u) {
        return fz_mesh_p2_f32(m->data, m->nx, i, j, s, t,
                              fz_mesh_bit(m->diag, (uint32_t)j * fz_mesh_ncell(m->nx, 2u) + i));
    }
#endif
    k = (uint32_t)j * m->nx + i;
    a = FZ_READ_F32(&m->data[k]);
    b = FZ_READ_F32(&m->data[k + 1u]);
    c = FZ_READ_F32(&m->data[k + m->nx]);
    d = FZ_READ_F32(&m->data[k + m->nx + 1u]);
    if (fz_mesh_bit(m->diag, (uint32_t)j * (uint32_t)(m->nx - 1u) + i) == 0u) {
        if (s >= t) {
            return a + s * (b - a) + t * (d - b);
        }
        return a + t * (c - a) + s * (d - c);
    }
    if (s + t <= 1.0f) {
        return a + s * (b - a) + t * (c - a);
    }
    return d + (1.0f - s) * (c - d) + (1.0f - t) * (b - d);
}

float fz_mesh_eval_f32(const fz_mesh_f32_t *m, float x, float y)
{
    return fz_mesh_lookup_f32(m, x, y);
}

#if defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM) && defined(FZ_MESH_FAST_ONLY)
#define FZ_MESH_C_LEFT_OUT 1
#endif

#if !defined(FZ_MESH_C_LEFT_OUT)
/* Interval and Q15 fraction (0 .. 32768) of the biased count u on one axis; *off gets the
 * interval's off field (its diagonal half in bit 15). */
static uint16_t fz_mesh_cell_q15(const fz_mesh_seg_q15_t *seg, uint16_t n, const uint8_t *map, uint8_t mbits,
                                 uint16_t u, uint16_t *frac, uint16_t *off)
{
    uint16_t last = (uint16_t)(n - 2u);
    uint16_t i;
    uint16_t pm;
    uint16_t d;
    uint32_t f;

#if defined(FZ_MESH_FAST_ONLY)
    (void)n;
    (void)last;
    i = FZ_MESH_READ_U8(&map[u >> (16u - mbits)]); /* fast: a map without scan steps */
#else
    if (map != NULL) {
        i = FZ_MESH_READ_U8(&map[u >> (16u - mbits)]);
        while (i < last && FZ_MESH_READ_U16(&seg[i + 1u].start) <= u) {
            ++i;
        }
    } else {
        uint16_t a = 0u;
        uint16_t z = last;
        while (a < z) {
            uint16_t mid = (uint16_t)((uint16_t)(a + z + 1u) >> 1);
            if (FZ_MESH_READ_U16(&seg[mid].start) <= u) {
                a = mid;
            } else {
                z = (uint16_t)(mid - 1u);
            }
        }
        i = a;
    }
#endif
    pm = FZ_MESH_READ_U16(&seg[i].pmul);
    d = (uint16_t)((uint16_t)(u - FZ_MESH_READ_U16(&seg[i].start)) * (uint16_t)(pm & 0x7FFFu));
    if ((pm & 0x8000u) == 0u) {
        f = d; /* a power-of-two width: d < width, so d' < 32768 */
    } else {
        f = ((uint32_t)d * FZ_MESH_READ_U16(&seg[i].recip)) >> 15;
    }
    *frac = (f > 32768u) ? (uint16_t)32768u : (uint16_t)f;
    *off = FZ_MESH_READ_U16(&seg[i].off);
    return i;
}
#endif

#if defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM)
/*
 * AVR cores with MUL: fz_mesh_lookup_q15() is the assembly of fz_mesh_avr.S, which reads the
 * struct and the interval records at these offsets and falls back to this C (fast == 0);
 * 'used' keeps it (and its name) under -flto.
 */
typedef char fz_mesh_q15_layout_check[(offsetof(fz_mesh_q15_t, fast) == 0 && offsetof(fz_mesh_q15_t, x_mmul) == 1
                                       && offsetof(fz_mesh_q15_t, y_mmul) == 2 && offsetof(fz_mesh_q15_t, x_map) == 3
                                       && offsetof(fz_mesh_q15_t, x_seg) == 5 && offsetof(fz_mesh_q15_t, y_map) == 7
                                       && offsetof(fz_mesh_q15_t, y_seg) == 9 && offsetof(fz_mesh_q15_t, data) == 11
                                       && sizeof(fz_mesh_seg_q15_t) == 8 && offsetof(fz_mesh_seg_q15_t, pmul) == 2
                                       && offsetof(fz_mesh_seg_q15_t, off) == 4 && offsetof(fz_mesh_seg_q15_t, recip) == 6
                                       && sizeof(void *) == 2) ? 1 : -1];
int16_t fz_mesh_lookup_q15_c(const fz_mesh_q15_t *m, int16_t x, int16_t y) __attribute__((used));
#define FZ_MESH_LOOKUP_Q15_C fz_mesh_lookup_q15_c
#else
#define FZ_MESH_LOOKUP_Q15_C fz_mesh_lookup_q15
#endif

#if defined(FZ_MESH_C_LEFT_OUT)
/*
 * FZ_MESH_FAST_ONLY with the assembly: every Q15 mesh of the build has the fast flag (generated
 * tables #error otherwise), so the portable C is left out and the assembly does not test the flag
 * (fz_mesh_avr.S). This stub keeps the name of its jump to the C (0, as NaN inputs give), which
 * nothing takes under the option.
 */
int16_t fz_mesh_lookup_q15_c(const fz_mesh_q15_t *m, int16_t x, int16_t y)
{
    (void)m;
    (void)x;
    (void)y;
    return 0;
}
#else

int16_t FZ_MESH_LOOKUP_Q15_C(const fz_mesh_q15_t *m, int16_t x, int16_t y)
{
    uint16_t ux = (uint16_t)((int32_t)x + 32768);
    uint16_t uy = (uint16_t)((int32_t)y + 32768);
    uint16_t s;
    uint16_t t;
    uint16_t i;
    uint16_t j;
    uint16_t ox;
    uint16_t oy;
    uint8_t anti;
    uint32_t k;
    uint32_t a;
    uint32_t b;
    uint32_t c;
    uint32_t d;
    uint32_t acc;
    const uint32_t one = 32768u;

    i = fz_mesh_cell_q15(m->x_seg, (uint16_t)(fz_mesh_ncell(m->nx, m->order) + 1u), m->x_map, m->mbits_x, ux, &s,
                         &ox);
    j = fz_mesh_cell_q15(m->y_seg, (uint16_t)(fz_mesh_ncell(m->ny, m->order) + 1u), m->y_map, m->mbits_y, uy, &t,
                         &oy);
#if defined(FZ_MESH_FAST_ONLY)
    anti = (uint8_t)((uint16_t)(ox ^ oy) >> 15); /* fast: separable, order 1 */
#else
    if (m->diag != NULL) {
        anti = fz_mesh_bit(m->diag, (uint32_t)j * fz_mesh_ncell(m->nx, m->order) + i);
    } else {
        anti = (uint8_t)((uint16_t)(ox ^ oy) >> 15);
    }
#endif
#if !defined(FZ_MESH_ORDER1_ONLY) && !defined(FZ_MESH_FAST_ONLY)
    if (m->order == 2u) {
        return fz_mesh_p2_q15(m->data, m->nx, i, j, s, t, anti);
    }
#endif
    k = (uint32_t)j * m->nx + i;
    a = (uint32_t)((int32_t)FZ_READ_Q15(&m->data[k]) + 32768);
    b = (uint32_t)((int32_t)FZ_READ_Q15(&m->data[k + 1u]) + 32768);
    c = (uint32_t)((int32_t)FZ_READ_Q15(&m->data[k + m->nx]) + 32768);
    d = (uint32_t)((int32_t)FZ_READ_Q15(&m->data[k + m->nx + 1u]) + 32768);
    if (anti == 0u) {
        if (s >= t) {
            acc = a * (one - s) + b * (uint32_t)(s - t) + d * t;
        } else {
            acc = a * (one - t) + c * (uint32_t)(t - s) + d * s;
        }
    } else if ((uint32_t)s + t <= one) {
        acc = a * (one - s - t) + b * s + c * t;
    } else {
        acc = d * ((uint32_t)s + t - one) + b * (one - t) + c * (one - s);
    }
    /* weights sum to 32768 and corners are <= 65535: acc < 2^31 */
    return (int16_t)((int32_t)((acc + (one >> 1)) >> 15) - 32768);
}
#endif /* the portable C */

float fz_mesh_eval_q15(const fz_mesh_q15_t *m, float x, float y)
{
    if (FZ_ISNAN(x) || FZ_ISNAN(y)) {
        return 0.0f;
    }
    return (float)fz_mesh_lookup_q15(m, fz_input_q15(x, m->x_min, m->x_max, m->x_qscale),
                                     fz_input_q15(y, m->y_min, m->y_max, m->y_qscale)) * m->out_lsb;
}
