/*
 * Candidate search as the programs run it (liblkio): every pair that can replace a motor
 * spread over `threads` worker threads, validated, merged in pair order and ranked, and
 * written as JSON. For the same seed the candidates are the same whatever the number of
 * threads.
 *
 * Thread-safety: safe from any thread on distinct arguments; starts and joins its own
 * worker threads within the call.
 */
#ifndef LK_CANDIDATES_H
#define LK_CANDIDATES_H

#include <jansson.h>
#include <stdint.h>

#include "lk/search.h"

struct lk_candidates {
    int n;       /* items kept (at most `count`), best first */
    int minima;  /* distinct minima found over all pairs */
    int valid;   /* how many of those validated */
    int pairs;   /* pairs searched */
    struct lk_candidate *items;
};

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
void lk_candidates_release(struct lk_candidates *c);

/* One candidate / the list as JSON (ids from `src`, the assembly searched). */
json_t *lk_candidate_to_json(const struct lk_assembly *src, const struct lk_candidate *c,
                             int with_assembly, int with_motion);
json_t *lk_candidates_to_json(const struct lk_assembly *src, const struct lk_candidates *c,
                              int with_assembly, int with_motion);

/* FNV-1a hash of the assembly's canonical text: says which assembly a list belongs to. */
uint64_t lk_assembly_fingerprint(const struct lk_assembly *a);

#endif
