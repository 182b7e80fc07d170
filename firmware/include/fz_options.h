/**
 * @file fz_options.h
 * @brief Build options of the C core for builds that pass no -D flags (the Arduino library).
 *
 * The options leave out code the generated tables do not need; each generated table that needs
 * the code #errors under the option, so no build reads a table the wrong way:
 * - FZ_Q15_MESH_ONLY: every Q15 table is a mesh; the uniform-grid Q15 lookups are left out
 *   (fz_table.h).
 * - FZ_MESH_FAST_ONLY: every Q15 mesh has the fast flag (order 1, maps without scan steps,
 *   separable diagonal); the portable-C mesh lookup is left out where the AVR assembly does the
 *   lookup, and reduced to the fast meshes' path elsewhere (fz_mesh.h).
 * - FZ_MESH_ORDER1_ONLY: no order-2 mesh; the quadratic lookups are left out (fz_mesh.h).
 *
 * This copy defines none: make firmware and fuzzygen.targets.build pass them as -D flags, decided
 * from the generated tables (fuzzygen.targets.build.mesh_only_defines). The Arduino library
 * (fuzzygen.arduino) ships its own fz_options.h, which defines the ones its tables allow.
 */
#ifndef FZ_OPTIONS_H
#define FZ_OPTIONS_H
#endif /* FZ_OPTIONS_H */
