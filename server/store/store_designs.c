/*
 * Designs and their step trees in the store. A step row is written once and never
 * changed; a design row carries the current step and a version that every change
 * increments, compared in the UPDATE itself so that of two writers on one version
 * exactly one succeeds.
 */
#include <stdlib.h>
#include <string.h>

#include "store/internal.h"

/* A design's columns, their format (internal.h) and their destinations in `d`. */
#define DESIGN_SELECT                                                                    \
    "SELECT d.id, d.project_id, p.team_id, d.name, d.version, d.root_step,"              \
    " d.current_step, d.created_at, d.created_by, d.updated_at"
#define DESIGN_FMT "iiisiiiiii"
#define DESIGN_OUT(d)                                                                    \
    &(d)->id, &(d)->project_id, &(d)->team_id, (d)->name, sizeof(d)->name,               \
        &(d)->version, &(d)->root_step, &(d)->current_step, &(d)->created_at,            \
        &(d)->created_by, &(d)->updated_at

void store_step_release(struct store_step *s)
{
    free(s->assembly);
    free(s->motors_remaining);
    free(s->summary);
    s->assembly = s->motors_remaining = s->summary = NULL;
}

/* The design row by id (no membership check), keeping `out->role`. */
static int design_row(int64_t design, struct store_design *out)
{
    return store__get("design row",
                      DESIGN_SELECT
                      " FROM designs d JOIN projects p ON p.id = d.project_id"
                      " WHERE d.id = ?",
                      "i", design, DESIGN_FMT, DESIGN_OUT(out));
}

int store__step_insert(int64_t design, int64_t parent, const char *kind,
                       const char *assembly, const char *motors, const char *summary,
                       int64_t user, int64_t now, int64_t *id)
{
    int rc = store__exec(STORE_OK, "step insert",
                         "INSERT INTO steps (design_id, parent_id, kind, assembly,"
                         " motors_remaining, summary, created_at, created_by)"
                         " VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                         "iIttttii", design, parent > 0 ? parent : 0, kind, assembly,
                         motors ? motors : "[]", summary ? summary : "{}", now, user);
    if (rc == STORE_OK)
        *id = store__last_id();
    return rc;
}

int store_design_create(int64_t project, int64_t user, const char *name,
                        const char *assembly, const char *motors, const char *summary,
                        struct store_design *out)
{
    int64_t now = store__now(), design = 0, step = 0;
    int rc = store__begin();
    if (rc != STORE_OK)
        return rc;
    rc = store__exec(STORE_OK, "design create",
                     "INSERT INTO designs (project_id, name, version, created_at,"
                     " created_by, updated_at) VALUES (?1, ?2, 1, ?3, ?4, ?3)",
                     "itii", project, name, now, user);
    if (rc == STORE_OK) {
        design = store__last_id();
        rc = store__step_insert(design, 0, "input", assembly, motors, summary, user, now,
                                &step);
    }
    if (rc == STORE_OK)
        rc = store__exec(
            STORE_OK, "design root",
            "UPDATE designs SET root_step = ?1, current_step = ?1 WHERE id = ?2", "ii",
            step, design);
    out->role = STORE_ROLE_NONE;
    if (rc == STORE_OK)
        rc = design_row(design, out);
    return store__commit(rc);
}

int store_design_get(int64_t design, int64_t user, struct store_design *out)
{
    return store__get("design get",
                      DESIGN_SELECT ", m.role FROM designs d JOIN projects p ON"
                                    " p.id = d.project_id" STORE_MEMBER_OF("p.team_id")
                                    " WHERE d.id = ?",
                      "ii", user, design, DESIGN_FMT "r", DESIGN_OUT(out), &out->role);
}

int store_design_list(int64_t project, int (*fn)(void *ctx, const struct store_design *d),
                      void *ctx)
{
    struct store_stmt q;
    struct store_design d = {.role = STORE_ROLE_NONE};
    store__query(&q, "design list",
                 DESIGN_SELECT " FROM designs d JOIN projects p ON p.id = d.project_id"
                               " WHERE d.project_id = ? ORDER BY d.id",
                 "i", project);
    while (store__next(&q, DESIGN_FMT, DESIGN_OUT(&d)) && fn(ctx, &d) == 0)
        ;
    return store__end(&q);
}

/* ------------------------------------------------------------------------------------ */
/* Steps                                                                                */
/* ------------------------------------------------------------------------------------ */

#define STEP_COLUMNS                                                                     \
    "id, design_id, parent_id, kind, motors_remaining, summary, created_at, created_by"
#define STEP_FMT "iiisSSii"
#define STEP_OUT(s)                                                                      \
    &(s)->id, &(s)->design_id, &(s)->parent_id, (s)->kind, sizeof(s)->kind,              \
        &(s)->motors_remaining, &(s)->summary, &(s)->created_at, &(s)->created_by

int store_step_get(int64_t design, int64_t step, int with_assembly,
                   struct store_step *out)
{
    memset(out, 0, sizeof *out);
    return store__get("step get",
                      with_assembly ? "SELECT " STEP_COLUMNS ", assembly FROM steps"
                                      " WHERE design_id = ? AND id = ?"
                                    : "SELECT " STEP_COLUMNS " FROM steps"
                                      " WHERE design_id = ? AND id = ?",
                      "ii", design, step, with_assembly ? STEP_FMT "S" : STEP_FMT,
                      STEP_OUT(out), &out->assembly);
}

int store_step_list(int64_t design, int (*fn)(void *ctx, const struct store_step *s),
                    void *ctx)
{
    struct store_stmt q;
    struct store_step s = {0};
    store__query(&q, "step list",
                 "SELECT " STEP_COLUMNS " FROM steps WHERE design_id = ? ORDER BY id",
                 "i", design);
    while (store__next(&q, STEP_FMT, STEP_OUT(&s))) {
        int stop = fn(ctx, &s);
        store_step_release(&s);
        if (stop)
            break;
    }
    return store__end(&q);
}

/*
 * Bump the design's version from `version`, setting its current step. STORE_CONFLICT
 * when the version moved on. Runs inside the caller's transaction.
 */
static int bump(int64_t design, int64_t version, int64_t step, int64_t now)
{
    return store__exec(STORE_CONFLICT, "design bump",
                       "UPDATE designs SET version = version + 1, current_step = ?,"
                       " updated_at = ? WHERE id = ? AND version = ?",
                       "iiii", step, now, design, version);
}

/* End a change of the design with outcome `rc`; on a conflict `out` is the design as it
 * stands, read after the rollback. */
static int settle(int rc, int64_t design, struct store_design *out)
{
    rc = store__commit(rc);
    if (rc == STORE_CONFLICT && design_row(design, out) != STORE_OK)
        return STORE_ERROR;
    return rc;
}

int store_design_checkout(int64_t design, int64_t version, int64_t step, int64_t user,
                          struct store_design *out)
{
    (void)user;
    int rc = store__begin();
    if (rc != STORE_OK)
        return rc;
    struct store_step s;
    rc = store_step_get(design, step, 0, &s);
    store_step_release(&s);
    if (rc == STORE_OK)
        rc = bump(design, version, step, store__now());
    if (rc == STORE_OK)
        rc = design_row(design, out);
    return settle(rc, design, out);
}

int store_step_add(int64_t design, int64_t version, int64_t parent, const char *kind,
                   const char *assembly, const char *motors, const char *summary,
                   int64_t user, struct store_design *out, int64_t *step_out)
{
    int64_t now = store__now(), step = 0;
    int rc = store__begin();
    if (rc != STORE_OK)
        return rc;
    rc = design_row(design, out);
    if (rc == STORE_OK && (out->version != version || out->current_step != parent))
        rc = STORE_CONFLICT;
    if (rc == STORE_OK)
        rc = store__step_insert(design, parent, kind, assembly, motors, summary, user,
                                now, &step);
    if (rc == STORE_OK)
        rc = bump(design, version, step, now);
    if (rc == STORE_OK)
        rc = design_row(design, out);
    rc = settle(rc, design, out);
    if (rc == STORE_OK)
        *step_out = step;
    return rc;
}

/* ------------------------------------------------------------------------------------ */
/* Searches                                                                             */
/* ------------------------------------------------------------------------------------ */

int store_search_put(int64_t design, int64_t step, const char *motor,
                     const char *candidates, int64_t user)
{
    return store__exec(STORE_OK, "search put",
                       "INSERT OR REPLACE INTO searches (design_id, step_id, motor,"
                       " candidates, made_by, created_at) VALUES (?, ?, ?, ?, ?, ?)",
                       "iittii", design, step, motor, candidates, user, store__now());
}

int store_search_get(int64_t design, int64_t step, char **candidates)
{
    *candidates = NULL;
    return store__get(
        "search get",
        "SELECT candidates FROM searches WHERE design_id = ? AND step_id = ?", "ii",
        design, step, "S", candidates);
}
