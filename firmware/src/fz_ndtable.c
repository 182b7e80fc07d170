/* Multilinear lookup in tables of 1 to 4 inputs on non-uniform axes: see fz_ndtable.h. */
#include "fz_ndtable.h"

#include <stddef.h>

#if defined(__AVR__)
#define FZ_ND_READ_U16(p) pgm_read_word(p)
#define FZ_ND_READ_U32(p) pgm_read_dword(p)
#else
#define FZ_ND_READ_U16(p) (*(p))
#define FZ_ND_READ_U32(p) (*(p))
#endif

float fz_ndlookup_f32(const fz_ndtable_f32_t *t, const float x[])
{
    float v[1u << FZ_ND_MAX_DIMS];
    float frac[FZ_ND_MAX_DIMS];
    size_t base = 0u;
    size_t stride[FZ_ND_MAX_DIMS];
    size_t s = 1u;
    uint8_t d;
    const uint8_t dims = t->dims;
    unsigned c;
    unsigned count;

    if (dims == 0u || dims > FZ_ND_MAX_DIMS) {
        return 0.0f;
    }
    for (d = 0u; d < dims; ++d) {
        const float *nd = t->node[d];
        const uint16_t n = t->n[d];
        float xi = x[d];
        float f;
        uint16_t lo = 0u;
        uint16_t hi = (uint16_t)(n - 1u);

        if (FZ_ISNAN(xi)) {
            return 0.0f;
        }
        if (xi < FZ_READ_F32(nd)) {
            xi = FZ_READ_F32(nd);
        }
        if (xi > FZ_READ_F32(nd + n - 1u)) {
            xi = FZ_READ_F32(nd + n - 1u);
        }
        while ((uint16_t)(hi - lo) > 1u) {   /* node[lo] <= xi, and xi < node[hi] or hi = n - 1 */
            const uint16_t mid = (uint16_t)((lo + hi) >> 1);
            if (xi >= FZ_READ_F32(nd + mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        f = (xi - FZ_READ_F32(nd + lo)) * FZ_READ_F32(t->inv[d] + lo);
        if (!(f > 0.0f)) {
            f = 0.0f;
        }
        if (f > 1.0f) {
            f = 1.0f;
        }
        frac[d] = f;
        stride[d] = s;
        base += (size_t)lo * s;
        s *= n;
    }
    count = 1u << dims;
    for (c = 0u; c < count; ++c) {
        size_t off = base;
        for (d = 0u; d < dims; ++d) {
            if ((c >> d) & 1u) {
                off += stride[d];
            }
        }
        v[c] = FZ_READ_F32(t->data + off);
    }
    for (d = 0u; d < dims; ++d) {   /* reduce along axis d: pairs (2k, 2k + 1) */
        const float tf = frac[d];
        const float uf = 1.0f - tf;
        count >>= 1;
        for (c = 0u; c < count; ++c) {
            v[c] = uf * v[2u * c] + tf * v[2u * c + 1u];
        }
    }
    return v[0];
}

int16_t fz_ndlookup_q15(const fz_ndtable_q15_t *t, const int16_t q[])
{
    uint32_t v[1u << FZ_ND_MAX_DIMS];
    uint32_t frac[FZ_ND_MAX_DIMS];
    size_t base = 0u;
    size_t stride[FZ_ND_MAX_DIMS];
    size_t s = 1u;
    uint8_t d;
    const uint8_t dims = t->dims;
    unsigned c;
    unsigned count;

    if (dims == 0u || dims > FZ_ND_MAX_DIMS) {
        return 0;
    }
    for (d = 0u; d < dims; ++d) {
        const uint16_t *st = t->start[d];
        const uint16_t u = (uint16_t)((uint16_t)q[d] ^ 0x8000u);   /* q + 32768 */
        uint16_t lo = 0u;
        uint16_t hi = (uint16_t)(t->n[d] - 1u);   /* cells 0 .. n - 2 */

        while ((uint16_t)(hi - lo) > 1u) {         /* start[lo] <= u, and u < start[hi] or hi = n - 1 */
            const uint16_t mid = (uint16_t)((lo + hi) >> 1);
            if (u >= FZ_ND_READ_U16(st + mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        /* (u - start) * recip < 2^31 + 2^15: u - start < width, recip <= 2^31 / width + 1/2 */
        frac[d] = ((uint32_t)(uint16_t)(u - FZ_ND_READ_U16(st + lo)) * FZ_ND_READ_U32(t->recip[d] + lo)) >> 16;
        stride[d] = s;
        base += (size_t)lo * s;
        s *= t->n[d];
    }
    count = 1u << dims;
    for (c = 0u; c < count; ++c) {
        size_t off = base;
        for (d = 0u; d < dims; ++d) {
            if ((c >> d) & 1u) {
                off += stride[d];
            }
        }
        v[c] = (uint32_t)((uint16_t)FZ_READ_Q15(t->data + off) ^ 0x8000u);   /* biased */
    }
    for (d = 0u; d < dims; ++d) {
        const uint32_t f = frac[d];          /* < 32768 */
        const uint32_t g = 32768u - f;
        count >>= 1;
        for (c = 0u; c < count; ++c) {
            v[c] = (v[2u * c] * g + v[2u * c + 1u] * f + 16384u) >> 15;   /* <= 65535 * 2^15 + 2^14 */
        }
    }
    return (int16_t)((int32_t)v[0] - 32768);
}
