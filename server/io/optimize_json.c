/*
 * Optimization runs as JSON (io layer): the objective terms, one generation's progress
 * and a finished job's summary, the documents the daemon's workers store and the batch
 * runs post (docs/API.md, the job's "progress" and the result step's "summary"). One
 * writer for both, so that a job reads the same whichever executor ran it.
 */
#include <math.h>

#include "lk/io.h"

json_t *lk_io_number(double x)
{
    return isfinite(x) ? json_real(x) : json_null();
}

json_t *lk_io_terms_to_json(const struct lk_objective_terms *t)
{
    return json_pack("{s:o,s:o,s:o,s:o,s:o,s:b}", "total", lk_io_number(t->total), "marker",
                     lk_io_number(t->marker), "state", lk_io_number(t->state), "joint", lk_io_number(t->joint),
                     "singular", lk_io_number(t->singular), "valid", t->valid);
}

json_t *lk_io_optrun_progress_to_json(const struct lk_optrun_progress *p)
{
    return json_pack("{s:I,s:I,s:o,s:o,s:o,s:o,s:o,s:o}", "generation",
                     (json_int_t)p->generation, "evaluations", (json_int_t)p->evaluations,
                     "best", lk_io_number(p->best), "mean", lk_io_number(p->mean), "sigma", lk_io_number(p->sigma),
                     "marker_rms", lk_io_number(p->terms.marker_rms), "sigma_min_min",
                     lk_io_number(p->terms.sigma_min_min), "terms", lk_io_terms_to_json(&p->terms));
}

json_t *lk_io_optrun_summary_to_json(const struct lk_optrun_result *r, long long job,
                                     long long seed)
{
    return json_pack("{s:s,s:I,s:I,s:I,s:s,s:o,s:o,s:o,s:o,s:o,s:o}", "kind", "optimize",
                     "job", (json_int_t)job, "evaluations", (json_int_t)r->evaluations,
                     "seed", (json_int_t)seed, "stop", r->stop, "before",
                     lk_io_terms_to_json(&r->before), "after", lk_io_terms_to_json(&r->after),
                     "marker_rms_before", lk_io_number(r->before.marker_rms), "marker_rms_after",
                     lk_io_number(r->after.marker_rms), "sigma_min_min_before",
                     lk_io_number(r->before.sigma_min_min), "sigma_min_min_after",
                     lk_io_number(r->after.sigma_min_min));
}
