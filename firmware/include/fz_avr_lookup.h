/*
 * Internal to the fuzzygen core (not an API): the AVR lookup bodies as assembler macros, for
 * fz_table_avr.S (fz_lookup_q15(), fz_lookup_q15_ns(), fz_lookup2_q15()) and for the hand-written
 * fz_step_q15() of fz_step_q15_avr.S, which expands them in place. An assembler header: only
 * #included by those .S files (the C preprocessor runs on them). Only for AVR cores with MUL,
 * without FZ_NO_ASM; fz_table.c describes the arithmetic. FZ_Q15_MESH_ONLY (a -D flag or the
 * Arduino library's fz_options.h) selects the mesh-only bodies.
 */
#ifndef FZ_AVR_LOOKUP_H
#define FZ_AVR_LOOKUP_H

#if !defined(__ASSEMBLER__)
#error "fz_avr_lookup.h holds assembler macros: include it from fz_table_avr.S / fz_step_q15_avr.S only"
#endif
#if !(defined(__AVR__) && defined(__AVR_HAVE_MUL__)) || defined(FZ_NO_ASM)
#error "fz_avr_lookup.h is internal to the AVR assembly of fz_table_avr.S and fz_step_q15_avr.S"
#endif

#include "fz_options.h"
#include <avr/io.h>

/* the I/O addresses that avr-gcc defines for inline assembly, for the .S files */
__SREG__ = _SFR_IO_ADDR(SREG)
__SP_L__ = _SFR_IO_ADDR(SPL)
__SP_H__ = _SFR_IO_ADDR(SPH)

#if defined(__AVR_HAVE_JMP_CALL__)
#define FZ_JMP jmp
#define FZ_CALL call
#else
#define FZ_JMP rjmp
#define FZ_CALL rcall
#endif

/* branch to lbl when the table at Z has a mesh (its mesh pointer, at Z+36, is not NULL);
 * r0 clobbered */
.macro FZ_IF_MESH lbl
    ldd  r0, Z+36
    tst  r0
    brne \lbl
    ldd  r0, Z+37
    tst  r0
    brne \lbl
.endm
.macro FZ_LERP_PRODUCT dL, dH, fL, fH
    mulsu \dH, \fH
    movw r16, r0
    mul  \dL, \fL
    ldi  r29, 0x80
    add  r29, r1
    adc  r16, r28
    adc  r17, r28
    mulsu \dH, \fL
    sbc  r17, r28
    add  r29, r0
    adc  r16, r1
    adc  r17, r28
    mul  \dL, \fH
    add  r29, r0
    adc  r16, r1
    adc  r17, r28
.endm
.macro FZ_LERP aL, aH, dL, dH, fL, fH
    sub  \dL, \aL
    sbc  \dH, \aH
    brvc 1f
    FZ_LERP_PRODUCT \dL, \dH, \fL, \fH
    sbrs \dH, 7
    rjmp 6f
    add  r16, \fL
    adc  r17, \fH
    rjmp 9f
6:  sub  r16, \fL
    sbc  r17, \fH
    rjmp 9f
1:  FZ_LERP_PRODUCT \dL, \dH, \fL, \fH
9:  add  \aL, r16
    adc  \aH, r17
.endm
/* the value of one cell: Z at its top-left entry, the row step (2 nx - 4, < 256) in the
 * register step, fx r23:r22, fy r21:r20, r28 = 0 -> r25:r24 (top and bottom row along x,
 * then along y); r16..r19, r26, r27, r29, r30, r31, r0, r1 clobbered */
.macro FZ_CELL step
    lpm  r26, Z+
    lpm  r27, Z+
    lpm  r18, Z+
    lpm  r19, Z+
    add  r30, \step
    adc  r31, r28
    FZ_LERP r26, r27, r18, r19, r22, r23
    movw r24, r26              /* top */
    lpm  r26, Z+
    lpm  r27, Z+
    lpm  r18, Z+
    lpm  r19, Z
    FZ_LERP r26, r27, r18, r19, r22, r23
    movw r18, r26              /* bottom */
    FZ_LERP r24, r25, r18, r19, r20, r21
.endm
/* the lookup with Z = t, r19:r18 = nx, r27:r26 = ny (both checked), x r23:r22, y r21:r20
 * -> r25:r24; r16, r17, r18..r31, r0 clobbered, r1 cleared */
.macro FZ_LOOKUP1
    clr  r28
    ldd  r24, Z+34             /* data */
    ldd  r25, Z+35
    subi r23, 0x80             /* x + 32768 */
    subi r21, 0x80             /* y + 32768 */
    dec  r26                   /* (y + 32768) * (ny - 1): iy in r31, fy in r21:r20 */
    mul  r21, r26
    movw r30, r0
    mul  r20, r26
    mov  r20, r0
    add  r30, r1
    mov  r21, r30
    adc  r31, r28
    mov  r26, r18              /* (x + 32768) * (nx - 1): ix in r17, fx in r23:r22 */
    dec  r26
    mul  r23, r26
    movw r16, r0
    mul  r22, r26
    mov  r22, r0
    add  r16, r1
    mov  r23, r16
    adc  r17, r28
    mul  r31, r18              /* Z = data + 2 (iy nx + ix) */
    add  r0, r17
    adc  r1, r28
    lsl  r0
    rol  r1
    add  r0, r24
    adc  r1, r25
    movw r30, r0
    mov  r24, r18              /* r24 = 2 nx - 4 (< 256), from the end of row iy to row iy + 1 */
    lsl  r24
    subi r24, 4
    FZ_CELL r24
    clr  r1
.endm
#if defined(FZ_Q15_MESH_ONLY)
/* every table is a mesh (fz_table.c): FZ_LOOKUP1_NS is the call of fz_mesh_lookup_q15_x on
 * t->mesh in X (t r25:r24, x r23:r22, y r21:r20 -> r25:r24; 10 cycles besides the mesh lookup,
 * which then takes one less than fz_mesh_lookup_q15), and
 * FZ_LOOKUP2 0 two calls of fz_mesh_lookup_q15 (the C ABI: r2..r17, r28, r29 kept, so b, x and
 * y wait in r3:r2, r7:r6, r17:r16; 27 cycles besides the two lookups); no uniform-grid code */
.macro FZ_LOOKUP1_NS
    movw r30, r24
    ldd  r26, Z+36             /* t->mesh, in X */
    ldd  r27, Z+37
    FZ_CALL fz_mesh_lookup_q15_x
.endm
.macro FZ_LOOKUP2 save
.if \save
.error "FZ_LOOKUP2 1: the uniform-grid fz_lookup2_q15 (not built with FZ_Q15_MESH_ONLY)"
.endif
    movw r2, r22               /* b */
    movw r6, r20               /* x */
    movw r16, r18              /* y */
    movw r30, r24
    ldd  r24, Z+36             /* a->mesh */
    ldd  r25, Z+37
    movw r22, r20
    movw r20, r18
    FZ_CALL fz_mesh_lookup_q15
    movw r4, r24               /* a's result */
    movw r30, r2
    ldd  r24, Z+36             /* b->mesh */
    ldd  r25, Z+37
    movw r22, r6
    movw r20, r16
    FZ_CALL fz_mesh_lookup_q15
.endm
#else
/* FZ_LOOKUP1_NS: fz_lookup_q15_ns() inline: t r25:r24, x r23:r22, y r21:r20 -> r25:r24 */
.macro FZ_LOOKUP1_NS
    movw r30, r24              /* Z = t */
    FZ_IF_MESH 76f             /* a mesh: fz_mesh_lookup_q15_x (fz_mesh_avr.S) */
    ld   r18, Z                /* nx */
    ldd  r19, Z+1
    ldd  r26, Z+2              /* ny */
    ldd  r27, Z+3
    cpi  r18, 130
    cpc  r19, r1
    brsh 78f
    cpi  r26, 130
    cpc  r27, r1
    brlo 77f
78: FZ_CALL fz_lookup_q15_c
    rjmp 79f
76: ldd  r26, Z+36             /* t->mesh, in X */
    ldd  r27, Z+37
    FZ_CALL fz_mesh_lookup_q15_x
    rjmp 79f
77: FZ_LOOKUP1
79:
.endm
/* fz_lookup2_q15: a r25:r24, b r23:r22, x r21:r20, y r19:r18, out r17:r16. Cell and fractions
 * as above, once; the second table reads the same cell of its data (r7:r6) with the same
 * row step (r2). Different grids or larger tables go to the C. FZ_LOOKUP2 save: the
 * body, for save 1 with the results in out and the fallback restoring what the entry
 * saved, for save 0 with the results in r5:r4 and r25:r24; it clobbers r2..r7, r16, r17,
 * r28, r29 besides the call-clobbered registers. */
.macro FZ_LOOKUP2 save
.if \save
    movw r4, r16               /* out */
.endif
    movw r2, r22               /* b */
    movw r30, r22
    ld   r16, Z                /* b->nx */
    ldd  r17, Z+1
    ldd  r28, Z+2              /* b->ny */
    ldd  r29, Z+3
    ldd  r6, Z+34              /* b->data */
    ldd  r7, Z+35
    movw r22, r20              /* x */
    movw r20, r18              /* y */
    FZ_IF_MESH 8f              /* b is a mesh: the C */
    movw r30, r24              /* Z = a */
    FZ_IF_MESH 8f
    ld   r18, Z                /* nx */
    ldd  r19, Z+1
    ldd  r26, Z+2              /* ny */
    ldd  r27, Z+3
    cp   r18, r16
    cpc  r19, r17
    brne 8f
    cp   r26, r28
    cpc  r27, r29
    brne 8f
    cpi  r18, 130
    cpc  r19, r1
    brsh 8f
    cpi  r26, 130
    cpc  r27, r1
    brlo 7f
8:  movw r18, r20              /* restore the arguments */
    movw r20, r22
    movw r22, r2
.if \save
    pop  r29
    pop  r28
    pop  r17
    pop  r16
    pop  r7
    pop  r6
    pop  r5
    pop  r4
    pop  r3
    pop  r2
    FZ_JMP fz_lookup2_q15_c
.else
    push r1                    /* the results via int16_t v[2] on the stack */
    push r1
    push r1
    push r1
    in   r16, __SP_L__
    in   r17, __SP_H__
    subi r16, 0xFF
    sbci r17, 0xFF
    FZ_CALL fz_lookup2_q15_c
    pop  r4
    pop  r5
    pop  r24
    pop  r25
    rjmp 79f
.endif
7:  clr  r28
    ldd  r24, Z+34             /* a->data */
    ldd  r25, Z+35
    subi r23, 0x80
    subi r21, 0x80
    dec  r26
    mul  r21, r26
    movw r30, r0
    mul  r20, r26
    mov  r20, r0
    add  r30, r1
    mov  r21, r30
    adc  r31, r28
    mov  r26, r18
    dec  r26
    mul  r23, r26
    movw r16, r0
    mul  r22, r26
    mov  r22, r0
    add  r16, r1
    mov  r23, r16
    adc  r17, r28
    mul  r31, r18              /* 2 (iy nx + ix) */
    add  r0, r17
    adc  r1, r28
    lsl  r0
    rol  r1
    add  r6, r0                /* the cell in b */
    adc  r7, r1
    add  r0, r24               /* the cell in a */
    adc  r1, r25
    movw r30, r0
    mov  r2, r18               /* row step */
    lsl  r2
    ldi  r24, 4
    sub  r2, r24
    FZ_CELL r2
.if \save
    movw r30, r4
    st   Z, r24                /* out[0] */
    std  Z+1, r25
.else
    movw r4, r24
.endif
    movw r30, r6
    FZ_CELL r2
.if \save
    movw r30, r4
    std  Z+2, r24              /* out[1] */
    std  Z+3, r25
.endif
    clr  r1
79:
.endm
#endif

#endif /* FZ_AVR_LOOKUP_H */
