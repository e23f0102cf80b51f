/*
 * libFuzzer harness for the linkage-assembly reader (include/lk/io.h): arbitrary bytes
 * go to lk_io_read_assembly(). A document the reader accepts must pass
 * lk_assembly_check(), survive lk_assembly_copy(), and round-trip: write it, read the
 * text back, write again, and the two texts are identical. Then a short simulation (at
 * most SIM_SAMPLES samples, small assemblies only) runs the solver on the fuzzed
 * geometry, and the motion document is built from its result.
 */
#include <math.h>
#include <string.h>

#include "fuzz.h"
#include "lk/io.h"
#include "lk/solve.h"

/* Per-input work stays small: the solver runs on assemblies up to this size only. */
#define SIM_MAX_COMPONENTS 48
#define SIM_SAMPLES 8

static void check_motion(const struct lk_assembly *a, const struct lk_motion *m, int want)
{
    FUZZ_CHECK(m->samples == want, "motion has %d samples, asked for %d", m->samples,
               want);
    FUZZ_CHECK(m->solved >= 0 && m->solved <= m->samples, "solved %d of %d", m->solved,
               m->samples);
    FUZZ_CHECK(!m->valid || m->solved == m->samples, "valid motion with %d of %d solved",
               m->solved, m->samples);
    FUZZ_CHECK(m->n_comps == a->n_comps && m->n_markers == a->n_markers,
               "motion sizes %d/%d, assembly %d/%d", m->n_comps, m->n_markers, a->n_comps,
               a->n_markers);
    FUZZ_CHECK(m->n_events >= 0, "%d events", m->n_events);
    for (int i = 0; i < m->n_events; i++)
        FUZZ_CHECK(memchr(m->events[i].detail, '\0', sizeof m->events[i].detail) != NULL,
                   "event %d detail not terminated", i);
    json_t *doc = lk_io_motion_to_json(a, m);
    FUZZ_CHECK(doc != NULL, "motion document not built");
    char *text = json_dumps(doc, JSON_COMPACT);
    FUZZ_CHECK(text != NULL, "motion document not serialisable");
    free(text);
    json_decref(doc);
}

static void simulate(const struct lk_assembly *a)
{
    if (a->n_comps > SIM_MAX_COMPONENTS)
        return;
    /* The assembly's own sample count when small (so the target can be compared). */
    int own = a->samples <= SIM_SAMPLES;
    struct lk_sim_options opt = {.samples = own ? 0 : SIM_SAMPLES, .flags = 0};
    struct lk_motion m;
    struct lk_error err;
    memset(&m, 0, sizeof m);
    lk_error_clear(&err);
    int rc = lk_simulate(a, &opt, &m, &err);
    if (rc == 0) {
        check_motion(a, &m, own ? a->samples : SIM_SAMPLES);
        if (a->has_target && a->target.samples == m.samples && m.solved == m.samples) {
            double rms, max;
            if (lk_marker_errors(a, &m, &a->target, &rms, &max) == 0)
                FUZZ_CHECK(!(rms > max * (1 + 1e-12) + 1e-300),
                           "marker rms %g above max %g", rms, max);
        }
    }
    lk_motion_release(&m);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    struct lk_assembly a, b, c;
    struct lk_error err;
    int rc = lk_io_read_assembly((const char *)data, size, &a, &err);
    if (rc != 0) {
        FUZZ_CHECK(rc < 0, "reader returned %d", rc);
        FUZZ_CHECK(memchr(err.text, '\0', sizeof err.text) &&
                       memchr(err.path, '\0', sizeof err.path),
                   "error text not terminated");
        return 0;
    }
    FUZZ_CHECK(lk_assembly_check(&a, &err) == 0,
               "accepted assembly fails the check: %s %s", err.path, err.text);

    char *w1 = lk_io_write_assembly(&a);
    FUZZ_CHECK(w1 != NULL, "write failed");
    rc = lk_io_read_assembly(w1, strlen(w1), &b, &err);
    FUZZ_CHECK(rc == 0, "written document not readable (%d): %s: %s\n%s", rc, err.path,
               err.text, w1);
    char *w2 = lk_io_write_assembly(&b);
    FUZZ_CHECK(w2 != NULL, "second write failed");
    FUZZ_CHECK(strcmp(w1, w2) == 0, "round trip changed the document:\n%s\n---\n%s", w1,
               w2);

    FUZZ_CHECK(lk_assembly_copy(&c, &a) == 0, "copy failed");
    char *w3 = lk_io_write_assembly(&c);
    FUZZ_CHECK(w3 != NULL && strcmp(w1, w3) == 0, "copy writes differently");
    free(w3);
    free(w2);
    free(w1);
    lk_assembly_release(&c);
    lk_assembly_release(&b);

    double L = lk_assembly_length(&a);
    FUZZ_CHECK(isfinite(L) && L > 0, "characteristic length %g", L);
    simulate(&a);
    lk_assembly_release(&a);
    return 0;
}
