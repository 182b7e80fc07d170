/* Bilinear table lookup: see fz_table.h for the layout and the edge semantics. */
#include "fz_table.h"

#include <stddef.h>

static float fz_clampf(float v, float lo, float hi)
{
    if (v < lo) {
        return lo;
    }
    if (v > hi) {
        return hi;
    }
    return v;
}

/*
 * fz_lookup_f32: see fz_table.h for the arithmetic. Both versions compute the same bits.
 */
#if defined(__GNUC__) && defined(__thumb2__) && defined(__ARM_ARCH) && (__ARM_ARCH >= 7) && defined(__ARM_FP) \
    && ((__ARM_FP & 4) != 0) && defined(__ARM_PCS_VFP) && !defined(FZ_NO_ASM)
/*
 * Thumb-2 with single-precision VFPv3 or later (Cortex-M4F, M7, M33, ...) and the hard-float
 * ABI (t in r0, x in s0, y in s1, result in s0): VCVT.U32.F32 rounds toward zero and saturates
 * (NaN would give 0, so NaN is caught first by one unordered compare of x with y), UMULL splits
 * the Q0.32 axis position into cell and fraction, VCVT.F32.U32 #32 converts the fraction.
 * Only caller-saved registers are used, so there is no stack frame. A table with a mesh
 * (t->mesh != NULL) tail-calls fz_mesh_lookup_f32().
 */
typedef char fz_f32_layout_check[(offsetof(fz_table_f32_t, x_cells) == 0 && offsetof(fz_table_f32_t, y_cells) == 4
                                  && offsetof(fz_table_f32_t, x_min) == 8 && offsetof(fz_table_f32_t, x_scale) == 12
                                  && offsetof(fz_table_f32_t, y_min) == 16 && offsetof(fz_table_f32_t, y_scale) == 20
                                  && offsetof(fz_table_f32_t, data) == 24 && offsetof(fz_table_f32_t, nx) == 28
                                  && offsetof(fz_table_f32_t, mesh) == 40 && sizeof(void *) == 4) ? 1 : -1];

__asm__(
    "    .pushsection .text.fz_lookup_f32,\"ax\",%progbits\n"
    "    .syntax unified\n"
    "    .thumb\n"
    "    .p2align 2\n"
    "    .global fz_lookup_f32\n"
    "    .type fz_lookup_f32, %function\n"
    "    .thumb_func\n"
    "fz_lookup_f32:\n"
    "    ldr          r1, [r0, #40]\n"     /* t->mesh */
    "    cbz          r1, 2f\n"
    "    mov          r0, r1\n"
    "    b.w          fz_mesh_lookup_f32\n" /* a mesh: its lookup, x and y still in s0, s1 */
    "2:  vcmp.f32     s0, s1\n"
    "    vmrs         APSR_nzcv, fpscr\n"
    "    bvs          1f\n"                 /* x or y is NaN */
    "    ldmia        r0!, {r1, r2}\n"      /* x_cells, y_cells */
    "    vldmia       r0!, {s2-s5}\n"       /* x_min, x_scale, y_min, y_scale; r0 = &t->data */
    "    vsub.f32     s0, s0, s2\n"
    "    vsub.f32     s1, s1, s4\n"
    "    vmul.f32     s0, s0, s3\n"
    "    vmul.f32     s1, s1, s5\n"
    "    vcvt.u32.f32 s0, s0\n"             /* U_x: toward zero, saturating */
    "    vcvt.u32.f32 s1, s1\n"
    "    vmov         r3, r12, s0, s1\n"
    "    umull        r3, r1, r3, r1\n"     /* r1 = ix, r3 = fraction (Q0.32) */
    "    umull        r12, r2, r12, r2\n"   /* r2 = iy, r12 = fraction */
    "    vmov         s0, s1, r3, r12\n"
    "    vcvt.f32.u32 s0, s0, #32\n"        /* tx */
    "    vcvt.f32.u32 s1, s1, #32\n"        /* ty */
    "    ldrh         r3, [r0, #4]\n"       /* nx */
    "    ldr          r0, [r0]\n"           /* data */
    "    mla          r1, r2, r3, r1\n"     /* iy * nx + ix */
    "    add          r0, r0, r1, lsl #2\n" /* &a */
    "    add          r1, r0, r3, lsl #2\n" /* &c, one row up */
    "    vldmia       r0, {s2-s3}\n"        /* a, b */
    "    vldmia       r1, {s4-s5}\n"        /* c, d */
    "    vmov.f32     s6, #1.0\n"
    "    vsub.f32     s7, s6, s0\n"         /* 1 - tx */
    "    vsub.f32     s6, s6, s1\n"         /* 1 - ty */
    "    vmul.f32     s2, s2, s7\n"
    "    vmla.f32     s2, s3, s0\n"         /* top = (1 - tx) a + tx b (VMLA rounds the product) */
    "    vmul.f32     s4, s4, s7\n"
    "    vmla.f32     s4, s5, s0\n"         /* bottom = (1 - tx) c + tx d */
    "    vmul.f32     s0, s6, s2\n"
    "    vmla.f32     s0, s1, s4\n"         /* (1 - ty) top + ty bottom */
    "    bx           lr\n"
    "1:  movs         r0, #0\n"
    "    vmov         s0, r0\n"
    "    bx           lr\n"
    "    .size fz_lookup_f32, . - fz_lookup_f32\n"
    "    .popsection\n");

#else

/*
 * (x - lo) * scale -> uint32 as VCVT.U32.F32 does it: toward zero, saturating (NaN is excluded
 * by the caller). The range tests look at the float32 bits, which soft-float targets do far
 * faster than float compares: bits 1 .. 0x7fffffff are the positive numbers, 0x4f800000 is 2^32.
 */
static uint32_t fz_axis_u32(float x, float lo, float scale)
{
    union {
        float f;
        uint32_t u;
    } v;
    const float d = x - lo;

    v.f = d * scale;
    if (v.u - 1u >= 0x7fffffffu) {
        return 0u; /* +-0 or negative */
    }
    if (v.u >= 0x4f800000u) {
        return 0xffffffffu; /* >= 2^32 or +Inf */
    }
    return (uint32_t)v.f;
}

/* f / 2^32 rounded to float32 as VCVT.F32.U32 #32 does it: the correctly rounded conversion,
 * then 32 off the exponent of a nonzero result (>= 1, so the result stays normal: exact) */
static float fz_frac_f32(uint32_t f)
{
    union {
        float f;
        uint32_t u;
    } v;

    v.f = (float)f;
    if (v.u != 0u) {
        v.u -= (uint32_t)32u << 23;
    }
    return v.f;
}

float fz_lookup_f32(const fz_table_f32_t *t, float x, float y)
{
    uint64_t px;
    uint64_t py;
    float tx;
    float ty;
    float ux;
    float uy;
    float l;
    float r;
    float top;
    float bot;
    const float *p;
    const float *q;

    if (t->mesh != NULL) {
        return fz_mesh_lookup_f32(t->mesh, x, y);
    }
    if (FZ_ISNAN(x) || FZ_ISNAN(y)) {
        return 0.0f;
    }
    px = (uint64_t)fz_axis_u32(x, t->x_min, t->x_scale) * t->x_cells;
    py = (uint64_t)fz_axis_u32(y, t->y_min, t->y_scale) * t->y_cells;
    tx = fz_frac_f32((uint32_t)px);
    ty = fz_frac_f32((uint32_t)py);
    p = t->data + ((size_t)(uint32_t)(py >> 32) * t->nx + (uint32_t)(px >> 32));
    q = p + t->nx;
    /* one rounding per operation, as in the assembly: every product is its own statement, so
     * no compiler contracts a multiply-add into an FMA */
    ux = 1.0f - tx;
    uy = 1.0f - ty;
    l = ux * FZ_READ_F32(&p[0]);
    r = tx * FZ_READ_F32(&p[1]);
    top = l + r;
    l = ux * FZ_READ_F32(&q[0]);
    r = tx * FZ_READ_F32(&q[1]);
    bot = l + r;
    l = uy * top;
    r = ty * bot;
    return l + r;
}

#endif

#if !defined(FZ_Q15_MESH_ONLY)
/*
 * One interpolation stage of fz_lookup_q15(): a + floor(((b - a) * f + 2^15) / 2^16), exact for
 * any int16 a, b and Q16 weight f. This equals the biased form documented in fz_table.h
 * (A * (2^s - fx) + B * fx + 2^(s-1)) >> s with f = fx << (16 - s), since A * 2^s / 2^s is exact.
 * The result lies between a and b, so it fits int16.
 */
#if defined(__GNUC__)
__attribute__((always_inline))
#endif
static inline int16_t fz_lerp_q15(int16_t a, int16_t b, uint16_t f)
{
    const int32_t d = (int32_t)b - (int32_t)a; /* -65535 .. 65535 */
    uint32_t s;

    if (d >= -32768 && d <= 32767) {
        /* |d * f| < 2^31; adding 2^31 makes the sum non-negative, so >> is a floor */
        s = (uint32_t)(d * (int32_t)f) + 0x80008000u;
        return (int16_t)((int32_t)a + (int32_t)(s >> 16) - 32768);
    }
    /* 17-bit difference (neighbours more than half the Q15 range apart): d = 2 h + l,
     * floor((d f + 2^15) / 2^16) = floor((h f + floor((l f + 2^15) / 2)) / 2^15) */
    {
        const uint32_t l = (uint32_t)d & 1u;
        const int32_t h = (d - (int32_t)l) / 2;
        s = (uint32_t)(h * (int32_t)f) + (((l != 0u ? (uint32_t)f : 0u) + 32768u) >> 1) + 0x80000000u;
        return (int16_t)((int32_t)a + (int32_t)(s >> 15) - 65536);
    }
}

/*
 * Portable Q15 lookup. The cell and its Q16 fraction come from one multiply: with
 * nx - 1 = 2^kx, u * (nx - 1) = (u >> s) << 16 | (u mod 2^s) << kx, s = 16 - kx.
 */
#if defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM)
/* reached only from the assembly (fz_table_avr.S): 'used' keeps it (and its name) under -flto */
int16_t fz_lookup_q15_c(const fz_table_q15_t *t, int16_t x, int16_t y) __attribute__((used));
#define FZ_LOOKUP_Q15_C fz_lookup_q15_c
#else
#define FZ_LOOKUP_Q15_C fz_lookup_q15
#endif

int16_t FZ_LOOKUP_Q15_C(const fz_table_q15_t *t, int16_t x, int16_t y)
{
    const uint16_t nx = t->nx;
    uint32_t px;
    uint32_t py;
    const int16_t *p;
    int16_t top;
    int16_t bot;

    if (t->mesh != NULL) {
        return fz_mesh_lookup_q15(t->mesh, x, y);
    }
    px = (uint32_t)((uint16_t)x ^ 0x8000u) * (uint16_t)(nx - 1u); /* x + 32768 */
    py = (uint32_t)((uint16_t)y ^ 0x8000u) * (uint16_t)(t->ny - 1u);
    p = t->data + ((size_t)(uint16_t)(py >> 16) * nx + (uint16_t)(px >> 16));
    top = fz_lerp_q15(FZ_READ_Q15(p), FZ_READ_Q15(p + 1), (uint16_t)px);
    bot = fz_lerp_q15(FZ_READ_Q15(p + nx), FZ_READ_Q15(p + nx + 1), (uint16_t)px);
    return fz_lerp_q15(top, bot, (uint16_t)py);
}

#if defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM)
/*
 * AVR (cores with MUL): fz_lookup_q15(), fz_lookup_q15_ns() and fz_lookup2_q15() are the
 * assembly of fz_table_avr.S (the same arithmetic, about 4x fewer cycles than the compiled C),
 * which reads the table at these offsets.
 */
typedef char fz_q15_layout_check[(offsetof(fz_table_q15_t, nx) == 0 && offsetof(fz_table_q15_t, ny) == 2
                                  && offsetof(fz_table_q15_t, data) == 34 && offsetof(fz_table_q15_t, mesh) == 36
                                  && sizeof(void *) == 2) ? 1 : -1];
#endif

#endif /* !FZ_Q15_MESH_ONLY */

#if defined(FZ_Q15_MESH_ONLY)
/*
 * FZ_Q15_MESH_ONLY (set by the builds of make firmware and fuzzygen.targets.build when every Q15
 * table of the generated tables is a mesh; a uniform table refuses to compile with it, #error):
 * fz_lookup_q15() is the mesh lookup of t->mesh and the uniform-grid code is left out of the image.
 */
#if defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM)
/* AVR: fz_lookup_q15(), fz_lookup_q15_ns() and fz_lookup2_q15() in fz_table_avr.S */
typedef char fz_q15_mesh_layout_check[(offsetof(fz_table_q15_t, mesh) == 36 && sizeof(void *) == 2) ? 1 : -1];
#else
int16_t fz_lookup_q15(const fz_table_q15_t *t, int16_t x, int16_t y)
{
    return fz_mesh_lookup_q15(t->mesh, x, y);
}
#endif
#endif /* FZ_Q15_MESH_ONLY */

#if defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM)
/* reached only from the assembly (fz_table_avr.S) */
void fz_lookup2_q15_c(const fz_table_q15_t *a, const fz_table_q15_t *b, int16_t x, int16_t y, int16_t out[2])
    __attribute__((used));
#define FZ_LOOKUP2_Q15_C fz_lookup2_q15_c
#else
#define FZ_LOOKUP2_Q15_C fz_lookup2_q15
#endif

/* The portable joint lookup: two lookups, the numbers of the AVR version by definition. */
void FZ_LOOKUP2_Q15_C(const fz_table_q15_t *a, const fz_table_q15_t *b, int16_t x, int16_t y, int16_t out[2])
{
    out[0] = fz_lookup_q15(a, x, y);
    out[1] = fz_lookup_q15(b, x, y);
}

int16_t fz_input_q15(float x, float lo, float hi, float qscale)
{
    float u;
    int32_t q;

    if (FZ_ISNAN(x)) {
        return 0;
    }
    u = (fz_clampf(x, lo, hi) - lo) * qscale + 0.5f; /* 0.5 .. 65536.5 */
    q = (int32_t)u - 32768;                         /* u >= 0: the cast is floor */
    if (q > 32767) {
        q = 32767;
    }
    return (int16_t)q;
}

float fz_surface_eval(const fz_surface_t *s, float x, float y)
{
#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15
    if (FZ_ISNAN(x) || FZ_ISNAN(y)) {
        return 0.0f;
    }
    return (float)fz_lookup_q15(s, fz_input_q15(x, s->x_min, s->x_max, s->x_qscale),
                                fz_input_q15(y, s->y_min, s->y_max, s->y_qscale)) * s->out_lsb;
#elif FZ_TABLE_FORMAT == FZ_FORMAT_MESH_Q15
    return fz_mesh_eval_q15(s, x, y);
#elif FZ_TABLE_FORMAT == FZ_FORMAT_MESH_F32
    return fz_mesh_eval_f32(s, x, y);
#else
    return fz_lookup_f32(s, x, y);
#endif
}
