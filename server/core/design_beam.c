/*
 * Automatic topology design (beyond the paper), the search itself (core): the "remove
 * one motor, add a link" loop without a designer, as a beam search over which motor to
 * replace next and which candidate to take, ranked by the final motion error against the
 * input. The candidates come from the caller's search (include/lk/design_beam.h); the
 * run layer's lk_design_auto() plugs in the threaded one.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lk/design_beam.h"

struct node {
    struct lk_assembly a;
    double marker_rms, sigma_min_min;
    char *log; /* one line per step */
};

static void node_release(struct node *n)
{
    lk_assembly_release(&n->a);
    free(n->log);
    n->log = NULL;
}

static int node_cmp(const void *x, const void *y)
{
    const struct node *p = x, *q = y;
    if (p->marker_rms != q->marker_rms)
        return p->marker_rms < q->marker_rms ? -1 : 1;
    return (p->sigma_min_min < q->sigma_min_min) - (p->sigma_min_min > q->sigma_min_min);
}

/* A candidate this close to the target is an exact link (units of L0). */
#define EXACT_RMS 1e-9

/* Two designs whose motion is the same to rounding: one of them is enough. */
static int same_motion(const struct node *p, const struct node *q)
{
    return fabs(p->marker_rms - q->marker_rms) <= 1e-12 * fmax(1.0, p->marker_rms) &&
           fabs(p->sigma_min_min - q->sigma_min_min) <= 1e-12 * fmax(1.0, p->sigma_min_min);
}

static char *append_line(const char *log, const char *line)
{
    size_t n = log ? strlen(log) : 0, m = strlen(line);
    char *out = malloc(n + m + 2);
    if (!out)
        return NULL;
    if (n)
        memcpy(out, log, n);
    memcpy(out + n, line, m);
    out[n + m] = '\n';
    out[n + m + 1] = '\0';
    return out;
}

int lk_design_beam(const struct lk_assembly *input, const struct lk_design_beam_options *opt,
                   const struct lk_design_searcher *search, struct lk_design_result *res,
                   struct lk_error *err)
{
    memset(res, 0, sizeof *res);
    lk_error_clear(err);
    int W = opt->beam > 0 ? opt->beam : 1, K = opt->per_motor > 0 ? opt->per_motor : 1;
    struct node *beam = calloc((size_t)W, sizeof *beam);
    int nb = 0, rc = 0, step = 0;
    if (!beam)
        return lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
    /* The input's own motion is the target of every step. */
    struct lk_motion m0;
    rc = lk_simulate(input, NULL, &m0, err);
    if (rc) {
        free(beam);
        return rc;
    }
    if (!m0.valid) {
        lk_motion_release(&m0);
        free(beam);
        return lk_error_set(err, LK_ESTATE, -1, NULL,
                            "the input does not move validly; nothing to design from");
    }
    rc = lk_assembly_copy(&beam[0].a, input);
    if (!rc && !beam[0].a.has_target) {
        rc = lk_target_from_motion(&beam[0].a.target, input, &m0);
        beam[0].a.has_target = 1;
    }
    lk_motion_release(&m0);
    if (rc) {
        nb = 1;
        goto nomem;
    }
    nb = 1;
    for (;;) {
        int open = 0;
        for (int i = 0; i < nb; i++)
            open += lk_assembly_joint_motors(&beam[i].a) > 0;
        if (!open)
            break;
        step++;
        int cap = nb * (beam[0].a.n_motors + 1) * K + nb, ne = 0;
        struct node *next = calloc((size_t)cap, sizeof *next);
        if (!next)
            goto nomem;
        for (int i = 0; i < nb; i++) {
            struct node *e = &beam[i];
            if (lk_assembly_joint_motors(&e->a) == 0) {
                next[ne++] = *e;
                memset(e, 0, sizeof *e);
                continue;
            }
            for (int m = 0; m < e->a.n_motors; m++) {
                if (e->a.motors[m].kind != LK_MOTOR_ANGLES)
                    continue;
                struct lk_candidates cs;
                int src = search->search(search->ctx, &e->a, m, K, &cs);
                if (src == LK_ENOMEM) {
                    free(next);
                    goto nomem;
                }
                if (src)
                    continue;
                /* An exact link for this motor: take it alone and search no further. */
                int exact = cs.n > 0 && cs.items[0].valid && cs.items[0].min.exact &&
                            cs.items[0].within_reach && cs.items[0].marker_rms <= EXACT_RMS;
                for (int k = 0; k < (exact ? 1 : cs.n) && ne < cap; k++) {
                    struct lk_candidate *c = &cs.items[k];
                    if (!c->valid)
                        continue;
                    char line[400];
                    snprintf(line, sizeof line,
                             "step %d: motor %s -> link %s:(%.4g, %.4g) - %s:(%.4g, %.4g), "
                             "length %.4g, marker_rms %.4g, sigma_min_min %.4g",
                             step, e->a.motors[m].id, e->a.comps[c->min.a].id, c->min.qa[0],
                             c->min.qa[1], e->a.comps[c->min.b].id, c->min.qb[0],
                             c->min.qb[1], c->min.length, c->marker_rms, c->sigma_min_min);
                    struct node *nn = &next[ne];
                    nn->a = c->assembly;
                    lk_assembly_init(&c->assembly);
                    nn->marker_rms = c->marker_rms;
                    nn->sigma_min_min = c->sigma_min_min;
                    nn->log = append_line(e->log, line);
                    ne++;
                }
                lk_candidates_release(&cs);
                if (exact)
                    break;
            }
        }
        for (int i = 0; i < nb; i++)
            node_release(&beam[i]);
        if (ne == 0) {
            free(next);
            rc = lk_error_set(err, LK_ESTATE, -1, NULL,
                              "step %d: no motor of any design in the beam has a valid "
                              "replacement; try a wider beam or another seed",
                              step);
            goto out;
        }
        qsort(next, (size_t)ne, sizeof *next, node_cmp);
        nb = 0;
        for (int i = 0; i < ne; i++) {
            if (nb < W && !(nb > 0 && same_motion(&beam[nb - 1], &next[i])))
                beam[nb++] = next[i];
            else
                node_release(&next[i]);
        }
        free(next);
        if (opt->progress)
            opt->progress(opt->progress_ctx, step, beam[0].marker_rms, beam[0].log);
    }
    res->final = calloc((size_t)nb, sizeof *res->final);
    if (!res->final)
        goto nomem;
    for (int i = 0; i < nb; i++) {
        struct lk_design_final *f = &res->final[res->n_final];
        if (lk_assembly_copy(&f->assembly, &beam[i].a))
            goto nomem_result;
        f->marker_rms = beam[i].marker_rms;
        f->sigma_min_min = beam[i].sigma_min_min;
        f->log = beam[i].log ? strdup(beam[i].log) : NULL;
        res->n_final++;
        if (beam[i].log && !f->log)
            goto nomem_result;
    }
    res->assembly = beam[0].a;
    lk_assembly_init(&beam[0].a);
    res->marker_rms = beam[0].marker_rms;
    res->sigma_min_min = beam[0].sigma_min_min;
    res->log = beam[0].log;
    beam[0].log = NULL;
    res->steps = step;
    goto out;
nomem_result:
    lk_design_result_release(res);
nomem:
    rc = lk_error_set(err, LK_ENOMEM, -1, NULL, "out of memory");
out:
    for (int i = 0; i < nb; i++)
        node_release(&beam[i]);
    free(beam);
    return rc;
}

void lk_design_result_release(struct lk_design_result *r)
{
    lk_assembly_release(&r->assembly);
    free(r->log);
    for (int i = 0; i < r->n_final; i++) {
        lk_assembly_release(&r->final[i].assembly);
        free(r->final[i].log);
    }
    free(r->final);
    memset(r, 0, sizeof *r);
}
