/*
 * fz_lookup_q15(), fz_lookup_q15_ns() and fz_lookup2_q15() by hand for AVR cores with MUL (the
 * portable C is in fz_table.c: fz_lookup_q15_c and fz_lookup2_q15_c there, which these fall
 * back to). The bodies are the macros of fz_avr_lookup.h, which fz_step_q15_avr.S expands in the
 * step too.
 *
 * Uniform grids (without FZ_Q15_MESH_ONLY): the same arithmetic as fz_table.c, about 4x fewer
 * cycles than the compiled C. Tables up to 129 x 129 points (the cell index and nx fit a byte);
 * larger ones go to the C. FZ_LERP a, d, f: d = d - a; a += hi16(d * f + 0x8000) with the 32-bit
 * signed x unsigned product built from four 8x8 multiplies (byte 0 cannot carry, so it is not
 * summed); r28 = 0, r29 and r17:r16 accumulate bytes 1..3. When d - a overflows int16 (V set)
 * the true difference is d -+ 2^16, so the high word is corrected by -+ f. A table with a mesh
 * goes to fz_mesh_lookup_q15 (fz_mesh_avr.S).
 *
 * Register contracts (the C ABI unless said): fz_lookup_q15 t r25:r24, x r23:r22, y r21:r20 ->
 * r25:r24; fz_lookup_q15_ns the same but it may also clobber r16, r17, r28, r29 (for the step);
 * fz_lookup2_q15 a r25:r24, b r23:r22, x r21:r20, y r19:r18, out r17:r16.
 *
 * The struct offsets (fz_table_q15_t: nx 0, ny 2, data 34, mesh 36) are checked in fz_table.c.
 */
#if defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM)

#include "fz_avr_lookup.h"

#if !defined(FZ_Q15_MESH_ONLY)

.section .text.fz_lookup_q15,"ax",@progbits
.global fz_lookup_q15
.type fz_lookup_q15, @function
fz_lookup_q15:
    movw r30, r24              /* Z = t */
    FZ_IF_MESH 6f              /* a mesh: fz_mesh_lookup_q15 (fz_mesh_avr.S) */
    ld   r18, Z                /* nx */
    ldd  r19, Z+1
    ldd  r26, Z+2              /* ny */
    ldd  r27, Z+3
    cpi  r18, 130
    cpc  r19, r1
    brsh 8f
    cpi  r26, 130
    cpc  r27, r1
    brlo 7f
8:  FZ_JMP fz_lookup_q15_c
6:  ldd  r26, Z+36             /* t->mesh, in X */
    ldd  r27, Z+37
    FZ_JMP fz_mesh_lookup_q15_x
7:  push r16
    push r17
    push r28
    push r29
    FZ_LOOKUP1
    pop  r29
    pop  r28
    pop  r17
    pop  r16
    ret
.size fz_lookup_q15, .-fz_lookup_q15
/* fz_lookup_q15_ns: fz_lookup_q15() that may also clobber r16, r17, r28, r29 (for the
 * hand-written FPD step of fz_step_q15_avr.S) */
.section .text.fz_lookup_q15_ns,"ax",@progbits
.global fz_lookup_q15_ns
.type fz_lookup_q15_ns, @function
fz_lookup_q15_ns:
    movw r30, r24              /* Z = t */
    FZ_IF_MESH 6f
    ld   r18, Z                /* nx */
    ldd  r19, Z+1
    ldd  r26, Z+2              /* ny */
    ldd  r27, Z+3
    cpi  r18, 130
    cpc  r19, r1
    brsh 8f
    cpi  r26, 130
    cpc  r27, r1
    brlo 7f
8:  FZ_JMP fz_lookup_q15_c
6:  ldd  r26, Z+36             /* t->mesh, in X */
    ldd  r27, Z+37
    FZ_JMP fz_mesh_lookup_q15_x
7:  FZ_LOOKUP1
    ret
.size fz_lookup_q15_ns, .-fz_lookup_q15_ns
.section .text.fz_lookup2_q15,"ax",@progbits
.global fz_lookup2_q15
.type fz_lookup2_q15, @function
fz_lookup2_q15:
    push r2
    push r3
    push r4
    push r5
    push r6
    push r7
    push r16
    push r17
    push r28
    push r29
    FZ_LOOKUP2 1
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
    ret
.size fz_lookup2_q15, .-fz_lookup2_q15
.text

#else /* FZ_Q15_MESH_ONLY */

/*
 * FZ_Q15_MESH_ONLY (every Q15 table is a mesh): fz_lookup_q15() is the mesh lookup of t->mesh,
 * 8 cycles before fz_mesh_lookup_q15_x (fz_mesh_avr.S, m in X): movw, two ldd, jmp; fz_lookup2_q15() is
 * the C's two lookups.
 */
.section .text.fz_lookup_q15,"ax",@progbits
.global fz_lookup_q15
.type fz_lookup_q15, @function
fz_lookup_q15:
    movw r30, r24
    ldd  r26, Z+36             /* t->mesh, in X */
    ldd  r27, Z+37
    FZ_JMP fz_mesh_lookup_q15_x
.size fz_lookup_q15, .-fz_lookup_q15
.section .text.fz_lookup_q15_ns,"ax",@progbits
.global fz_lookup_q15_ns
.type fz_lookup_q15_ns, @function
fz_lookup_q15_ns:
    movw r30, r24
    ldd  r26, Z+36
    ldd  r27, Z+37
    FZ_JMP fz_mesh_lookup_q15_x
.size fz_lookup_q15_ns, .-fz_lookup_q15_ns
.section .text.fz_lookup2_q15,"ax",@progbits
.global fz_lookup2_q15
.type fz_lookup2_q15, @function
fz_lookup2_q15:
    FZ_JMP fz_lookup2_q15_c
.size fz_lookup2_q15, .-fz_lookup2_q15
.text

#endif /* FZ_Q15_MESH_ONLY */

#endif /* __AVR__ && __AVR_HAVE_MUL__ && !FZ_NO_ASM */
