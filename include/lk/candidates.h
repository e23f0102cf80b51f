/*
 * Candidate search as the programs run it (run layer, liblkrun.a): every pair that can
 * replace a motor spread over `threads` worker threads, validated, merged in pair order
 * and ranked. For the same seed the candidates are the same whatever the number of
 * threads. The list itself is the core's struct lk_candidates (lk/search.h); its JSON is
 * io's (lk_candidates_to_json() in lk/io.h, included here).
 *
 * Thread-safety: safe from any thread on distinct arguments; starts and joins its own
 * worker threads within the call.
 */
#ifndef LK_CANDIDATES_H
#define LK_CANDIDATES_H

#include "lk/io.h"
#include "lk/search.h"

/*
 * Search motor `motor` of `a`: pair (ca, cb) only when both are >= 0, otherwise every
 * pair that can replace it. `opt` may be NULL (defaults). Keeps the best `count` (0:
 * all). Returns 0, or a negative code with `err` saying why (the motor cannot be
 * replaced, the pair cannot take over it, ...). Release `out` with
 * lk_candidates_release().
 */
int lk_candidates_search(const struct lk_assembly *a, int motor, int ca, int cb,
                         const struct lk_search_options *opt, int threads, int count,
                         struct lk_candidates *out, struct lk_error *err);

#endif
