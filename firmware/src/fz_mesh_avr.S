/*
 * fz_mesh_lookup_q15() by hand for AVR cores with MUL (the portable C is fz_mesh_lookup_q15_c
 * in fz_mesh.c, which this file falls back to). Same arithmetic, same bits: fz_mesh.c and
 * fuzzygen.sizing.mesh_lookup_q15 describe it. What the assembly handles: the meshes fuzzygen
 * marks fast (fz_mesh_q15_t.fast bit 7: order 1, nx <= 255, nx * ny <= 32768, both maps
 * without scan steps, separable diagonal bits); anything else jumps to the C with the arguments
 * untouched. Under FZ_MESH_FAST_ONLY (every generated mesh fast; a non-fast one #errors) the
 * flag is not tested and that C is a stub returning 0 that no table reaches.
 *
 * The struct (RAM) is read field by field in the order of the offsets below (ld X+), which
 * fz_mesh.c checks with offsetof; the maps, interval records (fz_mesh_seg_q15_t, 8 bytes) and
 * data are in flash (lpm).
 *
 * Per axis (FZ_MESH_AXIS): bucket u >> (16 - mbits) with one fmul by mmul = 2^(mbits - 1)
 * (mbits <= 8) or two muls by 2^(mbits - 8) (mbits > 8, a copy of the axis out of line); the
 * map gives the interval i (no scan: every breakpoint is a bucket edge); one pointer
 * Z = seg + 8 i then reads start, pmul, off (and recip): d = u - start, d' = d (pmul & 0x7FFF)
 * (the low word: d < 2^(shift + 1)), s = d' when pmul bit 15 is clear (a power-of-two width;
 * on a map of <= 8 bits every width is a multiple of 256 counts, so pmul < 256 and d' takes two
 * multiplies), else min((d' recip) >> 15, 32768) out of line: on a wider map for shift 7 and 8
 * (widths 129 .. 255, 257 .. 511 counts: d < 512) as (d 2 recip) >> 8 or (d recip) >> 8
 * straight from d (the same value, d' being d << (15 - shift); two multiplies), for any other
 * width through d' and the 16 x 16 product. off (the data offset i or j nx, bit 15 the axis's
 * half of the diagonal bit) is summed over the two axes in r25:r18: bit 15 of the sum is the
 * cell's diagonal bit (i + j nx < 2^15).
 *
 * The triangle and the cycle counts: at fz_mesh_lookup_q15 below.
 */
#if defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM)

#if defined(__AVR_HAVE_JMP_CALL__)
#define FZ_JMP jmp
#define FZ_CALL call
#else
#define FZ_JMP rjmp
#define FZ_CALL rcall
#endif

/* fz_mesh_q15_t on AVR (checked in fz_mesh.c): the order in which the routine reads it */
#define M_FAST 0
#define M_X_MMUL 1
#define M_Y_MMUL 2
#define M_X_MAP 3
#define M_X_SEG 5
#define M_Y_MAP 7
#define M_Y_SEG 9
#define M_DATA 11
#define M_NX 13

/*
 * Registers: the body uses only the call-clobbered registers (r18..r27, r30, r31, r0, r1; one
 * push / pop on one rare path), so the C-ABI entry fz_mesh_lookup_q15 and the step's
 * fz_mesh_lookup_q15_ns are one routine, without a stack frame. X walks the struct (RAM) field
 * by field with ld X+; Z reads the flash.
 *
 * FZ_MESH_AXIS: one axis. X at the axis's map field (left past its seg field), r24 = the fast
 * flags (bit wide tested first), mm (r16..r23, for fmul) = the register holding the axis's mmul,
 * tt a free register other than mm, u in uH:uL (biased count) -> the Q15 fraction in uH:uL;
 * first: the interval's off field into r25:r18 (hi:lo), else added to it (through tA, tB); tA,
 * tB, tt, Z, r0, r1 clobbered. The first axis keeps r19 and r24 (the y axis's mmul and the flags).
 * Cycles, counted: 52 (first axis) / 54 (second) for mbits <= 8 and a power-of-two width (the
 * map 11, FZ_MESH_SEG 26, the product 9, off 6 / 8), a width that is not a power of two + 41 /
 * + 37 (r19 saved on the first axis); mbits > 8: + 10 for a power of two, shift 7 + 23, shift 8
 * + 25, any other + 51 / + 47. fuzzygen.sizing.avr_lookup_cycles holds these figures (the
 * sizer's cycle budget).
 */
/* FZ_MESH_SEG: Z at the map entry -> Z = &seg[i] read up to its off field, d = u - start in
 * uH:uL, pmul in tB:tA (X at the axis's seg field, left past it; r0, r1 clobbered; 26 cycles) */
.macro FZ_MESH_SEG uL, uH, tA, tB
    lpm  \tA, Z                /* i = map[bucket] */
    ld   r30, X+               /* seg */
    ld   r31, X+
    ldi  \tB, 8
    mul  \tA, \tB
    add  r30, r0               /* Z = &seg[i] */
    adc  r31, r1
    lpm  \tA, Z+               /* start */
    lpm  \tB, Z+
    sub  \uL, \tA              /* d = u - start */
    sbc  \uH, \tB
    lpm  \tA, Z+               /* pmul */
    lpm  \tB, Z+
.endm
/* FZ_MESH_OFF: the interval's off field into r25:r18 (first axis), else added to it (6 / 8) */
.macro FZ_MESH_OFF tA, tB, first
.if \first
    lpm  r18, Z+               /* off */
    lpm  r25, Z+
.else
    lpm  \tA, Z+
    lpm  \tB, Z+
    add  r18, \tA
    adc  r25, \tB
.endif
.endm
.macro FZ_MESH_AXIS uL, uH, mm, tt, tA, tB, wide, first
    sbrc r24, \wide
    rjmp 5f                    /* mbits > 8: out of line */
    fmul \uH, \mm              /* r1 = u >> (16 - mbits) */
    ld   r30, X+               /* map */
    ld   r31, X+
    add  r30, r1
    clr  r1
    adc  r31, r1
    FZ_MESH_SEG \uL, \uH, \tA, \tB
    sbrc \tB, 7                /* recip != 32768: out of line */
    rjmp 7f
    mul  \uH, \tA              /* s = d' = d * pmul, the low word (d' < 32768; pmul < 256: */
    mov  \uH, r0               /* a width of 256 counts or more) */
    mul  \uL, \tA
    add  \uH, r1
    mov  \uL, r0
    FZ_MESH_OFF \tA, \tB, \first
9:
    .subsection 1
5:  mul  \uL, \mm              /* mbits 9 .. 15: bucket = uH p + hi(uL p), p = 2^(mbits - 8) */
    ld   r30, X+               /* map */
    ld   r31, X+
    clr  \tt
    add  r30, r1
    adc  r31, \tt
    mul  \uH, \mm
    add  r30, r0
    adc  r31, r1
    FZ_MESH_SEG \uL, \uH, \tA, \tB
    sbrc \tB, 7
    rjmp 6f
    mul  \uH, \tA              /* s = d' = d * pmul, the low word (any power of two) */
    mov  \uH, r0
    mul  \uL, \tB
    add  \uH, r0
    mul  \uL, \tA
    add  \uH, r1
    mov  \uL, r0
    FZ_MESH_OFF \tA, \tB, \first
    rjmp 9b
6:  sbrc \tA, 7                /* pmul 0x8080: shift 8 (width 257 .. 511, d < 512) */
    rjmp 12f
    cpi  \tB, 0x81             /* pmul 0x8100: shift 7 (width 129 .. 255, d < 256) */
    brne 7f                    /* any other width */
    FZ_MESH_OFF \tA, \tB, \first /* s = (d * 2 recip) >> 8 = (d' * recip) >> 15 (d' = d << 8, */
    lpm  r0, Z+                /* uH = 0; 2 recip < 2^16) in r31:r30 */
    lpm  r31, Z
    mov  r30, r0
    lsl  r30
    rol  r31
    mul  \uL, r30
    mov  r30, r1
    mul  \uL, r31
    movw \uL, r0
    add  \uL, r30
    clr  r30                   /* (clr keeps C) */
    adc  \uH, r30
    rjmp 9b
12: FZ_MESH_OFF \tA, \tB, \first /* s = (d * recip) >> 8 = (d' * recip) >> 15 (d' = d << 7) */
    lpm  r0, Z+                /* recip in r31:r30 */
    lpm  r31, Z
    mov  r30, r0
    mul  \uL, r30              /* bytes 1, 2 of dL recip + (dH recip << 8) in uH, r1 */
    bst  \uH, 0                /* T = dH (0 or 1) */
    mov  \uH, r1
    mul  \uL, r31
    add  \uH, r0
    clr  \uL                   /* (clr keeps C) */
    adc  r1, \uL
    brtc 1f
    add  \uH, r30
    adc  r1, r31
1:  mov  \uL, \uH
    mov  \uH, r1
    rjmp 9b
7:  andi \tB, 0x7F             /* any other width: d' = d * pmul, then s = (d' recip) >> 15 */
    mul  \uH, \tA
    mov  \uH, r0
    mul  \uL, \tB
    add  \uH, r0
    mul  \uL, \tA
    add  \uH, r1
    mov  \uL, r0
.if \first
    lpm  r18, Z+               /* off */
    lpm  r25, Z+
.else
    lpm  \tA, Z+
    lpm  \tB, Z+
    add  r18, \tA
    adc  r25, \tB
.endif
    lpm  r0, Z+                /* recip in r31:r30: s = (d' * recip) >> 15 */
    lpm  r31, Z
    mov  r30, r0
.if \first
    push r19                   /* the one scratch register the first axis lacks */
.endif
    mul  \uL, r30              /* bytes 1, 2, 3 of d' * recip in r19, uL, r1 */
    mov  r19, r1
    mul  \uL, r31
    add  r19, r0
    mov  \uL, r1
    brcc 1f
    inc  \uL                   /* uL' r31 + hi(uL' r30) < 2^16: no carry beyond */
1:  mul  \uH, r30
    add  r19, r0
    adc  \uL, r1
    clr  r30
    adc  r30, r30              /* the carry into byte 3 */
    mul  \uH, r31
    add  \uL, r0
    adc  r1, r30
    lsl  r19                   /* the C's min(s, 32768) never acts: d < width and recip < 32768 */
    rol  \uL                   /* give d' recip < 2^31 and (d recip) >> shift <= 32768 for every */
    rol  r1                    /* width 2 .. 65536 (checked exhaustively in tests/test_mesh_avr.py) */
    mov  \uH, r1
.if \first
    pop  r19
.endif
    rjmp 9b
    .subsection 0
.endm

/*
 * FZ_MESH_DIFF2 n, d1, x1, d2, x2: d1 -= x1, then d2 -= x2 (int16), 6 cycles. When one
 * overflows (the 17-bit case) the branch goes to FZ_MESH_OVF n (one rjmp there, placed in reach
 * of the branch): out of line r30 gets bit b of each difference that overflowed, and its bit n
 * too when the stored difference is negative (the true one is then d + 2^16, else d - 2^16), and
 * the lookup ends through the products with the correction (.Lfz_mesh_slow below; 14 .. 26 cycles more).
 */
.macro FZ_MESH_DIFF2 n, d1L, d1H, x1L, x1H, d2L, d2H, x2L, x2H
    sub  \d1L, \x1L
    sbc  \d1H, \x1H
    brvs .Lfz_mesh_o1_\n
    sub  \d2L, \x2L
    sbc  \d2H, \x2H
    brvs .Lfz_mesh_o2_\n
.endm
.macro FZ_MESH_OVF n, d1H, d2L, d2H, x2L, x2H, b1, n1, b2, n2
.Lfz_mesh_o1_\n\():
    rjmp .Lfz_mesh_s1_\n
.Lfz_mesh_o2_\n\():
    rjmp .Lfz_mesh_s2_\n
    .subsection 1
.Lfz_mesh_s1_\n\():
    ldi  r30, \b1
    sbrc \d1H, 7
    ori  r30, \n1
    sub  \d2L, \x2L
    sbc  \d2H, \x2H
    brvc .Lfz_mesh_s3_\n
    ori  r30, \b2
    sbrc \d2H, 7
    ori  r30, \n2
    rjmp .Lfz_mesh_s3_\n
.Lfz_mesh_s2_\n\():
    ldi  r30, \b2
    sbrc \d2H, 7
    ori  r30, \n2
.Lfz_mesh_s3_\n\():
    rjmp .Lfz_mesh_slow
    .subsection 0
.endm

/*
 * FZ_MESH_PRODUCTS: the four triangles' sum: base r25:r24, dA (weight s r23:r22) r27:r26, dB
 * (weight t r21:r20) r19:r18 -> the accumulator r25:r24:r31:r18 (bits 15 .. 30 the result, before
 * the shift); r27 = 0, r0, r1, r19, r26 clobbered; 48 cycles.
 */
.macro FZ_MESH_PRODUCTS
    lsr  r25                   /* acc = base << 15 | 2^14 */
    ror  r24
    ldi  r31, 0x80
    ror  r31
    mulsu r19, r21             /* dB t (mulsu / fmul take r16..r23 only) */
    add  r24, r0
    adc  r25, r1
    mulsu r19, r20
    mov  r19, r27              /* dA's high byte, for mulsu */
    clr  r27                   /* the zero from here (C, the product's sign, kept) */
    sbc  r25, r27
    add  r31, r0
    adc  r24, r1
    adc  r25, r27
    mul  r18, r21
    add  r31, r0
    adc  r24, r1
    adc  r25, r27
    mul  r18, r20
    mov  r18, r0               /* byte 0 */
    add  r31, r1
    adc  r24, r27
    adc  r25, r27
    mulsu r19, r23             /* dA s */
    add  r24, r0
    adc  r25, r1
    mulsu r19, r22
    sbc  r25, r27
    add  r31, r0
    adc  r24, r1
    adc  r25, r27
    mul  r26, r23
    add  r31, r0
    adc  r24, r1
    adc  r25, r27
    mul  r26, r22
    add  r18, r0
    adc  r31, r1
    adc  r24, r27
    adc  r25, r27
.endm

/* Z += 2 n (r1 = 0) */
.macro FZ_MESH_ROW n
    add  r30, \n
    adc  r31, r1
    add  r30, \n
    adc  r31, r1
.endm

/*
 * fz_mesh_lookup_q15 = fz_mesh_lookup_q15_ns: m r25:r24, x r23:r22, y r21:r20 -> r25:r24, the C
 * ABI (r1 cleared, r2..r17, r28, r29 kept); the _ns contract (r16, r17, r28, r29 may be
 * clobbered too) is kept. fz_mesh_lookup_q15_x (one cycle less) takes m in X instead: what
 * fz_lookup_q15 and the step call, having read t->mesh. Meshes without the fast flag jump to
 * fz_mesh_lookup_q15_c with the arguments untouched (m in r25:r24, from X).
 *
 * The triangle: with the Q15 weights the biased barycentric sum is
 * acc = A * 32768 + s (B - A) + t (D - B) (main diagonal, s >= t; the other three triangles
 * alike; the far one B + (32768 - s) (C - D) + t (D - B)), so the result is
 * base + floor((s dA + t dB + 2^14) / 2^15) on the int16 corners. The accumulator r25:r24:r31:r26
 * (byte 0 in r18 once free) starts as base << 15 | 2^14 (bytes 3, 2: base >> 1; bit 7 of byte 1:
 * the base's low bit), the
 * two signed x unsigned products are added modulo 2^32 and bits 15 .. 30 are the result (bit 31,
 * where the unsigned view of a negative base differs, is dropped). A corner difference that
 * overflows int16 is the 17-bit difference d -+ 2^16, corrected by -+ w << 16 afterwards.
 *
 * Cycles, counted (mbits <= 8, power-of-two widths, FZ_MESH_FAST_ONLY; without it the entry
 * tests the fast flag, + 2): entry 9, the axes 52 + 54, the triangle 104 .. 110: the diagonal
 * bit, data pointer and nx 14 (main diagonal) / 13 (anti-diagonal), the choice 3 (s >= t),
 * 4 (s < t), 7 (anti-diagonal, near: s + t <= 32768 as t <= 32768 - s) or 8 (far, which takes
 * 32768 - s as its weight); the corners 22 / 22 / 23 / 26; the differences 6, the jump to the
 * products 2 (not from the far triangle), the products 48, the end with the return 9: 219 .. 225
 * in all, the C ABI's and the step's alike (simavr, tests/test_mesh_avr.py;
 * benchmarks/bench_mcu.py). A 17-bit difference takes the out-of-line end: 14 .. 26 more.
 */
    .section .text.fz_mesh_lookup_q15, "ax", @progbits
    .global fz_mesh_lookup_q15
    .type fz_mesh_lookup_q15, @function
    .global fz_mesh_lookup_q15_ns
    .type fz_mesh_lookup_q15_ns, @function
    .global fz_mesh_lookup_q15_x
    .type fz_mesh_lookup_q15_x, @function
fz_mesh_lookup_q15:
fz_mesh_lookup_q15_ns:
    movw r26, r24              /* X = m */
fz_mesh_lookup_q15_x:          /* m in X (fz_lookup_q15, the step: r25:r24 not read) */
    ld   r24, X+               /* fast */
#if !defined(FZ_MESH_FAST_ONLY)
    sbrs r24, 7
    rjmp 99f                   /* not fast: the C */
#endif
    ld   r18, X+               /* x_mmul */
    ld   r19, X+               /* y_mmul */
    subi r23, 0x80             /* biased counts */
    subi r21, 0x80
    FZ_MESH_AXIS r22, r23, r18, r25, r18, r25, 0, 1 /* s r23:r22, r25:r18 = off_x */
    FZ_MESH_AXIS r20, r21, r19, r24, r19, r24, 1, 0 /* t r21:r20, r25:r18 += off_y */
    lsl  r18                   /* 2 k, C = the diagonal bit */
    rol  r25
    ld   r30, X+               /* data */
    ld   r31, X+
    ld   r19, X                /* nx (< 256) */
    brcc 19f
    add  r30, r18              /* anti-diagonal: Z = &data[k] (A; B = A + 1, C = A + nx, D = C + 1) */
    adc  r31, r25
    dec  r19                   /* nx - 1 */
    clr  r1                    /* the zero of FZ_MESH_ROW */
    ldi  r24, 0x00             /* 32768 - s: s + t <= 32768 iff t <= 32768 - s */
    ldi  r25, 0x80
    sub  r24, r22
    sbc  r25, r23
    cp   r24, r20
    cpc  r25, r21
    brlo 50f
    lpm  r24, Z+               /* A + s (B - A) + t (C - A) */
    lpm  r25, Z+
    lpm  r26, Z+
    lpm  r27, Z+
    dec  r19                   /* nx - 2 */
    FZ_MESH_ROW r19
    lpm  r18, Z+
    lpm  r19, Z
    FZ_MESH_DIFF2 a, r26, r27, r24, r25, r18, r19, r24, r25
    rjmp 60f
19: add  r30, r18              /* main diagonal: Z = &data[k] */
    adc  r31, r25
    dec  r19                   /* nx - 1 */
    clr  r1
    cp   r22, r20              /* s >= t? */
    cpc  r23, r21
    brlo 20f
    lpm  r24, Z+               /* A + s (B - A) + t (D - B) */
    lpm  r25, Z+
    lpm  r26, Z+
    lpm  r27, Z+
    FZ_MESH_ROW r19
    lpm  r18, Z+
    lpm  r19, Z
    FZ_MESH_DIFF2 m, r18, r19, r26, r27, r26, r27, r24, r25
    rjmp 60f
    FZ_MESH_OVF m, r19, r26, r27, r24, r25, 2, 8, 1, 4
20: lpm  r24, Z+               /* A + s (D - C) + t (C - A) */
    lpm  r25, Z+
    FZ_MESH_ROW r19
    lpm  r18, Z+
    lpm  r19, Z+
    lpm  r26, Z+
    lpm  r27, Z
    FZ_MESH_DIFF2 a, r26, r27, r18, r19, r18, r19, r24, r25
    rjmp 60f
    FZ_MESH_OVF a, r27, r18, r19, r24, r25, 1, 4, 2, 8 /* the other three triangles' */
50: movw r22, r24              /* B + (32768 - s) (C - D) + t (D - B) */
    dec  r19                   /* nx - 2 */
    adiw r30, 2
    lpm  r24, Z+               /* B */
    lpm  r25, Z+
    FZ_MESH_ROW r19
    lpm  r26, Z+               /* C */
    lpm  r27, Z+
    lpm  r18, Z+               /* D */
    lpm  r19, Z
    FZ_MESH_DIFF2 a, r26, r27, r18, r19, r18, r19, r24, r25
60: FZ_MESH_PRODUCTS
    lsl  r31                   /* bits 15 .. 30 */
    rol  r24
    rol  r25
    clr  r1
    ret
.Lfz_mesh_slow:
    FZ_MESH_PRODUCTS           /* a corner difference beyond int16 (flags in r30) */
    sbrs r30, 0                /* dA + 2^16 when stored negative (acc += s << 16), else dA - 2^16 */
    rjmp 72f
    sbrc r30, 2
    rjmp 73f
    sub  r24, r22
    sbc  r25, r23
    rjmp 72f
73: add  r24, r22
    adc  r25, r23
72: sbrs r30, 1                /* dB alike with t */
    rjmp 71f
    sbrc r30, 3
    rjmp 74f
    sub  r24, r20
    sbc  r25, r21
    rjmp 71f
74: add  r24, r20
    adc  r25, r21
71: lsl  r31
    rol  r24
    rol  r25
    clr  r1
    ret
99: movw r24, r26              /* m, as it came */
    sbiw r24, 1
    FZ_JMP fz_mesh_lookup_q15_c
    .size fz_mesh_lookup_q15, . - fz_mesh_lookup_q15

#endif
