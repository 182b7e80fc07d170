/* Multilinear lookup in tables of 1 to 4 inputs: see fz_ndtable.h. */
#include "fz_ndtable.h"

#include <stddef.h>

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
        float xi = x[d];
        float f;
        uint16_t i;

        if (FZ_ISNAN(xi)) {
            return 0.0f;
        }
        if (xi < t->lo[d]) {
            xi = t->lo[d];
        }
        if (xi > t->hi[d]) {
            xi = t->hi[d];
        }
        f = (xi - t->lo[d]) * t->scale[d];
        if (!(f > 0.0f)) {
            f = 0.0f;
        }
        if (f >= (float)(t->n[d] - 1u)) {
            i = (uint16_t)(t->n[d] - 2u);
            frac[d] = 1.0f;
        } else {
            i = (uint16_t)f;
            frac[d] = f - (float)i;   /* exact: f and i are within a factor of 2 or i = 0 */
        }
        stride[d] = s;
        base += (size_t)i * s;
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
        const uint32_t u = (uint32_t)((uint16_t)q[d] ^ 0x8000u);   /* q + 32768 */
        const uint8_t sh = t->shift[d];
        stride[d] = s;
        base += (size_t)(u >> sh) * s;
        frac[d] = u & ((1u << sh) - 1u);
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
        const uint8_t sh = t->shift[d];
        const uint32_t f = frac[d];
        const uint32_t g = (1u << sh) - f;
        const uint32_t half = 1u << (sh - 1u);
        count >>= 1;
        for (c = 0u; c < count; ++c) {
            v[c] = (v[2u * c] * g + v[2u * c + 1u] * f + half) >> sh;   /* <= 65535 * 2^15 + 2^14 */
        }
    }
    return (int16_t)((int32_t)v[0] - 32768);
}
