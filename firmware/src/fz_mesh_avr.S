/*
 * fz_mesh_lookup_q15() by hand for AVR cores with MUL (the portable C is fz_mesh_lookup_q15_c
 * in fz_mesh.c, which this file falls back to). Same arithmetic, same bits: fz_mesh.c and
 * fuzzygen.sizing.mesh_lookup_q15 describe it. What the assembly handles: the meshes fuzzygen
 * marks fast (fz_mesh_q15_t.fast bit 7: order 1, nx <= 255, nx * ny <= 32768, both maps
 * without scan steps, separable diagonal bits); anything else jumps to the C with the arguments
 * untouched. Under FZ_MESH_FAST_ONLY (every generated mesh fast; a non-fast one #errors) that C
 * is a stub returning 0 that no table reaches.
 *
 * The struct (RAM) is read field by field in the order of the offsets below (ld X+), which
 * fz_mesh.c checks with offsetof; the maps, interval records (fz_mesh_seg_q15_t, 8 bytes) and
 * data are in flash (lpm).
 *
 * Per axis (FZ_MESH_AXIS): bucket u >> (16 - mbits) with one fmul by mmul = 2^(mbits - 1)
 * (mbits <= 8) or two muls by 2^(mbits - 8) (mbits > 8); the map gives the interval i (no scan:
 * every breakpoint is a bucket edge); one pointer Z = seg + 8 i then reads start, pmul, off
 * (and recip): d = u - start, d' = d (pmul & 0x7FFF) (the low word: d < 2^(shift + 1)), s = d'
 * when pmul bit 15 is clear (a power-of-two width), else min((d' recip) >> 15, 32768) out of
 * line: for shift 7 and 8 (widths 129 .. 255, 257 .. 511 counts: d < 512) as (d recip) >> 7 or
 * >> 8 straight from d (the same value, d' being d << (15 - shift); two multiplies), for any
 * other width through d' and the 16 x 16 product. off (the data offset i or j nx, bit 15 the axis's half of the diagonal bit) is summed
 * over the two axes in r25:r18: bit 15 of the sum is the cell's diagonal bit (i + j nx < 2^15).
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
 * Cycles, counted: 55 (first axis) / 57 (second) for mbits <= 8 and a power-of-two width;
 * mbits > 8: + 8; a width that is not a power of two: shift 7 + 16, shift 8 + 18 (d < 256) or
 * + 19, any other + 40 (first axis + 44: r19 saved). fuzzygen.sizing.avr_lookup_cycles holds
 * these figures (the sizer's cycle budget).
 */
.macro FZ_MESH_AXIS uL, uH, mm, tt, tA, tB, wide, first
    sbrc r24, \wide
    rjmp 5f                    /* mbits > 8: out of line */
    fmul \uH, \mm              /* r1 = u >> (16 - mbits) */
    ld   r30, X+               /* map */
    ld   r31, X+
    add  r30, r1
    clr  r1
    adc  r31, r1
6:  lpm  \tA, Z                /* i = map[bucket] */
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
    sbrc \tB, 7                /* recip != 32768: out of line */
    rjmp 7f
    mul  \uH, \tA              /* s = d' = d * pmul, the low word, over d (d' < 32768) */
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
9:
    .subsection 1
5:  mul  \uL, \mm              /* mbits 9 .. 15: bucket = uH p + hi(uL p), p = 2^(mbits - 8) */
    mov  \tt, r1
    mul  \uH, \mm
    ld   r30, X+               /* map */
    ld   r31, X+
    add  r30, r0
    adc  r31, r1
    add  r30, \tt
    clr  r1
    adc  r31, r1
    rjmp 6b
7:  cpi  \tB, 0x81             /* pmul 0x8100: shift 7 (width 129 .. 255, d < 256) */
    breq 10f
    cpi  \tA, 0x80             /* pmul 0x8080: shift 8 (width 257 .. 511, d < 512) */
    cpc  \tB, \tA
    brne 11f
.if \first                     /* s = (d * recip) >> 8 = (d' * recip) >> 15 (d' = d << 7) */
    lpm  r18, Z+               /* off */
    lpm  r25, Z+
.else
    lpm  \tA, Z+
    lpm  \tB, Z+
    add  r18, \tA
    adc  r25, \tB
.endif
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
10:
.if \first                     /* s = (d * recip) >> 7 = (d' * recip) >> 15 (d' = d << 8, uH = 0) */
    lpm  r18, Z+               /* off */
    lpm  r25, Z+
.else
    lpm  \tA, Z+
    lpm  \tB, Z+
    add  r18, \tA
    adc  r25, \tB
.endif
    lpm  r0, Z+                /* recip in r31:r30 */
    lpm  r31, Z
    mov  r30, r0
    mul  \uL, r30              /* dL recip in r1, uH, T (bit 7 of byte 0) */
    bst  r0, 7
    mov  \uH, r1
    mul  \uL, r31
    add  \uH, r0
    clr  r30                   /* (clr keeps C) */
    adc  r1, r30
    lsl  \uH                   /* >> 7 */
    rol  r1
    bld  \uH, 0
    mov  \uL, \uH
    mov  \uH, r1
    rjmp 9b
11: andi \tB, 0x7F             /* any other width: d' = d * pmul, then s = (d' recip) >> 15 */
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
 * FZ_MESH_DIFF: d -= x (int16); when it overflows (the 17-bit case) bit of r30 is set, and nbit
 * too when the stored difference is negative (the true one is then d + 2^16, else d - 2^16).
 * 4 cycles without overflow.
 */
.macro FZ_MESH_DIFF dL, dH, xL, xH, bit, nbit
    sub  \dL, \xL
    sbc  \dH, \xH
    brvc 1f
    ori  r30, \bit
    sbrc \dH, 7
    ori  r30, \nbit
1:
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
 * ABI (r1 cleared, r2..r17, r28, r29 kept). fz_step_q15.c calls the _ns name, whose contract
 * (r16, r17, r28, r29 may be clobbered too) this keeps. Meshes without the fast flag jump to
 * fz_mesh_lookup_q15_c with the arguments untouched.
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
 * Cycles, counted (mbits <= 8, power-of-two widths): entry 11, the axes 55 + 57, the triangle
 * 108 .. 119: the diagonal bit, data pointer and nx 12, the choice 4 (main diagonal, s >= t),
 * 5 (s < t), 9 (anti-diagonal, near) or 10 (far); the corners 22 / 22 / 23 / 29 (the far one
 * negates s); the differences 9, the jump to the products 2 (not from the far triangle), the
 * products 48, the end with the return 11: 231 .. 242 in all, the C ABI's and the step's alike
 * (simavr, tests/test_mesh_avr.py; benchmarks/bench_mcu.py). A 17-bit difference adds about 8.
 */
    .section .text.fz_mesh_lookup_q15, "ax", @progbits
    .global fz_mesh_lookup_q15
    .type fz_mesh_lookup_q15, @function
    .global fz_mesh_lookup_q15_ns
    .type fz_mesh_lookup_q15_ns, @function
fz_mesh_lookup_q15:
fz_mesh_lookup_q15_ns:
    movw r26, r24              /* X = m */
    ld   r24, X+               /* fast */
    sbrs r24, 7
    rjmp 99f                   /* not fast: the C */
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
    brcs 39f
    add  r30, r18              /* Z = &data[k] (A; B = A + 1, C = A + nx, D = C + 1) */
    adc  r31, r25
    dec  r19                   /* nx - 1 */
    clr  r1                    /* the zero of FZ_MESH_ROW */
    cp   r22, r20              /* main diagonal: s >= t? */
    cpc  r23, r21
    brlo 20f
    lpm  r24, Z+               /* A + s (B - A) + t (D - B) */
    lpm  r25, Z+
    lpm  r26, Z+
    lpm  r27, Z+
    FZ_MESH_ROW r19
    lpm  r18, Z+
    lpm  r19, Z
    clr  r30                   /* overflow flags */
    FZ_MESH_DIFF r18, r19, r26, r27, 2, 8
    FZ_MESH_DIFF r26, r27, r24, r25, 1, 4
    rjmp 60f
20: lpm  r24, Z+               /* A + s (D - C) + t (C - A) */
    lpm  r25, Z+
    FZ_MESH_ROW r19
    lpm  r18, Z+
    lpm  r19, Z+
    lpm  r26, Z+
    lpm  r27, Z
    clr  r30
    FZ_MESH_DIFF r26, r27, r18, r19, 1, 4
    FZ_MESH_DIFF r18, r19, r24, r25, 2, 8
    rjmp 60f
39: add  r30, r18
    adc  r31, r25
    dec  r19
    clr  r1
    movw r24, r22              /* anti-diagonal: s + t <= 32768? */
    add  r24, r20
    adc  r25, r21
    brcs 50f                   /* s = t = 32768 */
    subi r24, 0x01
    sbci r25, 0x80
    brcc 50f
    lpm  r24, Z+               /* A + s (B - A) + t (C - A) */
    lpm  r25, Z+
    lpm  r26, Z+
    lpm  r27, Z+
    dec  r19                   /* nx - 2 */
    FZ_MESH_ROW r19
    lpm  r18, Z+
    lpm  r19, Z
    clr  r30
    FZ_MESH_DIFF r26, r27, r24, r25, 1, 4
    FZ_MESH_DIFF r18, r19, r24, r25, 2, 8
    rjmp 60f
50: subi r23, 0x80             /* B + (32768 - s) (C - D) + t (D - B) */
    com  r23
    neg  r22
    sbci r23, 0xFF
    dec  r19                   /* nx - 2 */
    adiw r30, 2
    lpm  r24, Z+               /* B */
    lpm  r25, Z+
    FZ_MESH_ROW r19
    lpm  r26, Z+               /* C */
    lpm  r27, Z+
    lpm  r18, Z+               /* D */
    lpm  r19, Z
    clr  r30
    FZ_MESH_DIFF r26, r27, r18, r19, 1, 4
    FZ_MESH_DIFF r18, r19, r24, r25, 2, 8
60: lsr  r25                   /* the four triangles: base r25:r24, dA (weight s r23:r22) */
    ror  r24                   /* r27:r26, dB (weight t r21:r20) r19:r18 */
    ldi  r31, 0x80             /* acc = base << 15 | 2^14 */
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
    tst  r30
    brne 70f
71: lsl  r31                   /* bits 15 .. 30 */
    rol  r24
    rol  r25
    clr  r1
    ret
70: sbrs r30, 0                /* dA + 2^16 when stored negative (acc += s << 16), else dA - 2^16 */
    rjmp 72f
    sbrc r30, 2
    rjmp 73f
    sub  r24, r22
    sbc  r25, r23
    rjmp 72f
73: add  r24, r22
    adc  r25, r23
72: sbrs r30, 1                /* dB alike with t */
    rjmp 71b
    sbrc r30, 3
    rjmp 74f
    sub  r24, r20
    sbc  r25, r21
    rjmp 71b
74: add  r24, r20
    adc  r25, r21
    rjmp 71b
99: movw r24, r26              /* m, as it came */
    sbiw r24, 1
    FZ_JMP fz_mesh_lookup_q15_c
    .size fz_mesh_lookup_q15, . - fz_mesh_lookup_q15

#endif
