/*
 * Generated assemblies for the benchmarks: valid linkage-assembly structures (FORMAT.md)
 * of any size, built with the lk_assembly_add_*() verbs, so that solver timings can be
 * taken beyond the sizes of the example characters.
 *
 * Thread-safety: the generators touch nothing but the assembly they fill.
 */
#ifndef LK_BENCH_GEN_H
#define LK_BENCH_GEN_H

#include "lk/assembly.h"

/*
 * A motorized character skeleton in `a` (uninitialised on entry; caller releases it with
 * lk_assembly_release()): a fixed body, a phase-driver crank and `n_bones` bones in a
 * branching tree of limbs of four bones, every joint a pin with a joint motor that
 * follows a_j = a0 + A sin(2 pi j / samples + phase), all parameters fixed (no
 * randomness), so the same call gives the same assembly. Each limb's tip carries a
 * marker. The assembly has n_bones + 2 components and passes lk_assembly_check(). Returns
 * 0, LK_EINVAL (n_bones < 1, samples < 8) or LK_ENOMEM; on failure `a` is left empty.
 */
int bench_gen_skeleton(struct lk_assembly *a, int n_bones, int samples);

#endif
