/*
 * Designs and their step trees in the store. A step row is written once and never
 * changed; a design row carries the current step and a version that every change
 * increments, compared in the UPDATE itself so that of two writers on one version
 * exactly one succeeds.
 */
#include <sqlite3.h>
#include <stdlib.h>
#include <string.h>

#include "store/internal.h"

#define DESIGN_COLUMNS                                                                   \
    "d.id, d.project_id, p.team_id, d.name, d.version, d.root_step, d.current_step,"     \
    " d.created_at, d.created_by, d.updated_at"

static void read_design(sqlite3_stmt *st, struct store_design *d, int with_role)
{
    d->id = sqlite3_column_int64(st, 0);
    d->project_id = sqlite3_column_int64(st, 1);
    d->team_id = sqlite3_column_int64(st, 2);
    store__copy_column(st, 3, d->name, sizeof d->name);
    d->version = sqlite3_column_int64(st, 4);
    d->root_step = sqlite3_column_int64(st, 5);
    d->current_step = sqlite3_column_int64(st, 6);
    d->created_at = sqlite3_column_int64(st, 7);
    d->created_by = sqlite3_column_int64(st, 8);
    d->updated_at = sqlite3_column_int64(st, 9);
    d->role = with_role ? store_role_parse((const char *)sqlite3_column_text(st, 10))
                        : STORE_ROLE_NONE;
}

void store_step_release(struct store_step *s)
{
    free(s->assembly);
    free(s->motors_remaining);
    free(s->summary);
    s->assembly = s->motors_remaining = s->summary = NULL;
}

/* The design row by id (no membership check), keeping `out->role`. */
static int design_row(sqlite3 *db, int64_t design, struct store_design *out)
{
    sqlite3_stmt *st = NULL;
    int rc = store__prepare(db,
                            "SELECT " DESIGN_COLUMNS " FROM designs d"
                            " JOIN projects p ON p.id = d.project_id WHERE d.id = ?",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, design);
    int s = sqlite3_step(st);
    enum store_role role = out->role;
    if (s == SQLITE_ROW) {
        read_design(st, out, 0);
        out->role = role;
        rc = STORE_OK;
    } else {
        rc = s == SQLITE_DONE ? STORE_NOTFOUND : store__fail(db, s, "design row");
    }
    sqlite3_finalize(st);
    return rc;
}

/* Insert a step; its id in `*id`. */
static int insert_step(sqlite3 *db, int64_t design, int64_t parent, const char *kind,
                       const char *assembly, const char *motors, const char *summary,
                       int64_t user, int64_t now, int64_t *id)
{
    sqlite3_stmt *st = NULL;
    int rc = store__prepare(db,
                            "INSERT INTO steps (design_id, parent_id, kind, assembly,"
                            " motors_remaining, summary, created_at, created_by)"
                            " VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, design);
    if (parent > 0)
        sqlite3_bind_int64(st, 2, parent);
    sqlite3_bind_text(st, 3, kind, -1, SQLITE_STATIC);
    sqlite3_bind_text(st, 4, assembly, -1, SQLITE_STATIC);
    sqlite3_bind_text(st, 5, motors ? motors : "[]", -1, SQLITE_STATIC);
    sqlite3_bind_text(st, 6, summary ? summary : "{}", -1, SQLITE_STATIC);
    sqlite3_bind_int64(st, 7, now);
    sqlite3_bind_int64(st, 8, user);
    int s = sqlite3_step(st);
    if (s == SQLITE_DONE) {
        *id = sqlite3_last_insert_rowid(db);
        rc = STORE_OK;
    } else {
        rc = store__fail(db, s, "step insert");
    }
    sqlite3_finalize(st);
    return rc;
}

int store_design_create(int64_t project, int64_t user, const char *name,
                        const char *assembly, const char *motors, const char *summary,
                        struct store_design *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db || store__begin(db) != STORE_OK)
        return STORE_ERROR;
    int64_t now = store__now(), design = 0, step = 0;
    int rc = store__prepare(db,
                            "INSERT INTO designs (project_id, name, version, created_at,"
                            " created_by, updated_at) VALUES (?1, ?2, 1, ?3, ?4, ?3)",
                            &st);
    if (rc != STORE_OK)
        goto out;
    sqlite3_bind_int64(st, 1, project);
    sqlite3_bind_text(st, 2, name, -1, SQLITE_STATIC);
    sqlite3_bind_int64(st, 3, now);
    sqlite3_bind_int64(st, 4, user);
    int s = sqlite3_step(st);
    if (s != SQLITE_DONE) {
        rc = store__fail(db, s, "design create");
        goto out;
    }
    design = sqlite3_last_insert_rowid(db);
    sqlite3_finalize(st);
    st = NULL;
    rc = insert_step(db, design, 0, "input", assembly, motors, summary, user, now, &step);
    if (rc != STORE_OK)
        goto out;
    rc = store__prepare(
        db, "UPDATE designs SET root_step = ?1, current_step = ?1 WHERE id = ?2", &st);
    if (rc != STORE_OK)
        goto out;
    sqlite3_bind_int64(st, 1, step);
    sqlite3_bind_int64(st, 2, design);
    s = sqlite3_step(st);
    if (s != SQLITE_DONE) {
        rc = store__fail(db, s, "design root");
        goto out;
    }
    sqlite3_finalize(st);
    st = NULL;
    out->role = STORE_ROLE_NONE;
    rc = design_row(db, design, out);
    if (rc == STORE_OK)
        rc = store__commit(db);
out:
    sqlite3_finalize(st);
    if (rc != STORE_OK)
        store__rollback(db);
    return rc;
}

int store_design_get(int64_t design, int64_t user, struct store_design *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "SELECT " DESIGN_COLUMNS ", m.role FROM designs d"
                            " JOIN projects p ON p.id = d.project_id"
                            " JOIN members m ON m.team_id = p.team_id AND m.user_id = ?"
                            " WHERE d.id = ?",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, user);
    sqlite3_bind_int64(st, 2, design);
    rc = store__step_one(db, st, "design get");
    if (rc == STORE_OK)
        read_design(st, out, 1);
    sqlite3_finalize(st);
    return rc;
}

int store_design_list(int64_t project, int (*fn)(void *ctx, const struct store_design *d),
                      void *ctx)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc =
        store__prepare(db,
                       "SELECT " DESIGN_COLUMNS " FROM designs d"
                       " JOIN projects p ON p.id = d.project_id WHERE d.project_id = ?"
                       " ORDER BY d.id",
                       &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, project);
    int s;
    while ((s = sqlite3_step(st)) == SQLITE_ROW) {
        struct store_design d;
        read_design(st, &d, 0);
        if (fn(ctx, &d) != 0)
            break;
    }
    rc = s == SQLITE_DONE || s == SQLITE_ROW ? STORE_OK
                                             : store__fail(db, s, "design list");
    sqlite3_finalize(st);
    return rc;
}

/* ------------------------------------------------------------------------------------ */
/* Steps                                                                                */
/* ------------------------------------------------------------------------------------ */

static int read_step(sqlite3_stmt *st, struct store_step *s, int with_assembly)
{
    memset(s, 0, sizeof *s);
    s->id = sqlite3_column_int64(st, 0);
    s->design_id = sqlite3_column_int64(st, 1);
    s->parent_id = sqlite3_column_int64(st, 2);
    store__copy_column(st, 3, s->kind, sizeof s->kind);
    s->motors_remaining = store__dup_column(st, 4);
    s->summary = store__dup_column(st, 5);
    s->created_at = sqlite3_column_int64(st, 6);
    s->created_by = sqlite3_column_int64(st, 7);
    if (with_assembly)
        s->assembly = store__dup_column(st, 8);
    if (!s->motors_remaining || !s->summary || (with_assembly && !s->assembly)) {
        store_step_release(s);
        return STORE_ERROR;
    }
    return STORE_OK;
}

#define STEP_COLUMNS                                                                     \
    "id, design_id, parent_id, kind, motors_remaining, summary, created_at, created_by"

int store_step_get(int64_t design, int64_t step, int with_assembly,
                   struct store_step *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            with_assembly ? "SELECT " STEP_COLUMNS ", assembly FROM steps"
                                            " WHERE design_id = ? AND id = ?"
                                          : "SELECT " STEP_COLUMNS " FROM steps"
                                            " WHERE design_id = ? AND id = ?",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, design);
    sqlite3_bind_int64(st, 2, step);
    int s = sqlite3_step(st);
    if (s == SQLITE_ROW)
        rc = read_step(st, out, with_assembly);
    else
        rc = s == SQLITE_DONE ? STORE_NOTFOUND : store__fail(db, s, "step get");
    sqlite3_finalize(st);
    return rc;
}

int store_step_list(int64_t design, int (*fn)(void *ctx, const struct store_step *s),
                    void *ctx)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(
        db, "SELECT " STEP_COLUMNS " FROM steps WHERE design_id = ? ORDER BY id", &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, design);
    int s;
    while ((s = sqlite3_step(st)) == SQLITE_ROW) {
        struct store_step step;
        if (read_step(st, &step, 0) != STORE_OK) {
            sqlite3_finalize(st);
            return STORE_ERROR;
        }
        int stop = fn(ctx, &step);
        store_step_release(&step);
        if (stop)
            break;
    }
    rc = s == SQLITE_DONE || s == SQLITE_ROW ? STORE_OK : store__fail(db, s, "step list");
    sqlite3_finalize(st);
    return rc;
}

/*
 * Bump the design's version from `version`, setting its current step. STORE_CONFLICT
 * when the version moved on. Runs inside the caller's transaction.
 */
static int bump(sqlite3 *db, int64_t design, int64_t version, int64_t step, int64_t now)
{
    sqlite3_stmt *st = NULL;
    int rc = store__prepare(db,
                            "UPDATE designs SET version = version + 1, current_step = ?,"
                            " updated_at = ? WHERE id = ? AND version = ?",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, step);
    sqlite3_bind_int64(st, 2, now);
    sqlite3_bind_int64(st, 3, design);
    sqlite3_bind_int64(st, 4, version);
    int s = sqlite3_step(st);
    if (s == SQLITE_DONE)
        rc = sqlite3_changes(db) > 0 ? STORE_OK : STORE_CONFLICT;
    else
        rc = store__fail(db, s, "design bump");
    sqlite3_finalize(st);
    return rc;
}

int store_design_checkout(int64_t design, int64_t version, int64_t step, int64_t user,
                          struct store_design *out)
{
    (void)user;
    sqlite3 *db = store_db();
    if (!db || store__begin(db) != STORE_OK)
        return STORE_ERROR;
    struct store_step s;
    int rc = store_step_get(design, step, 0, &s);
    if (rc == STORE_OK) {
        store_step_release(&s);
        rc = bump(db, design, version, step, store__now());
    }
    if (rc == STORE_OK) {
        rc = design_row(db, design, out);
        if (rc == STORE_OK)
            rc = store__commit(db);
        return rc == STORE_OK ? STORE_OK : (store__rollback(db), rc);
    }
    store__rollback(db);
    if (rc == STORE_CONFLICT && design_row(db, design, out) != STORE_OK)
        return STORE_ERROR;
    return rc;
}

int store_step_add(int64_t design, int64_t version, int64_t parent, const char *kind,
                   const char *assembly, const char *motors, const char *summary,
                   int64_t user, struct store_design *out, int64_t *step_out)
{
    sqlite3 *db = store_db();
    if (!db || store__begin(db) != STORE_OK)
        return STORE_ERROR;
    int64_t now = store__now(), step = 0;
    int rc = design_row(db, design, out);
    if (rc == STORE_OK && (out->version != version || out->current_step != parent))
        rc = STORE_CONFLICT;
    if (rc == STORE_OK)
        rc = insert_step(db, design, parent, kind, assembly, motors, summary, user, now,
                         &step);
    if (rc == STORE_OK)
        rc = bump(db, design, version, step, now);
    if (rc == STORE_OK)
        rc = design_row(db, design, out);
    if (rc == STORE_OK)
        rc = store__commit(db);
    if (rc == STORE_OK) {
        *step_out = step;
        return STORE_OK;
    }
    store__rollback(db);
    if (rc == STORE_CONFLICT && design_row(db, design, out) != STORE_OK)
        return STORE_ERROR;
    return rc;
}

/* ------------------------------------------------------------------------------------ */
/* Searches                                                                             */
/* ------------------------------------------------------------------------------------ */

int store_search_put(int64_t design, int64_t step, const char *motor,
                     const char *candidates, int64_t user)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "INSERT OR REPLACE INTO searches (design_id, step_id, motor,"
                            " candidates, made_by, created_at) VALUES (?, ?, ?, ?, ?, ?)",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, design);
    sqlite3_bind_int64(st, 2, step);
    sqlite3_bind_text(st, 3, motor, -1, SQLITE_STATIC);
    sqlite3_bind_text(st, 4, candidates, -1, SQLITE_STATIC);
    sqlite3_bind_int64(st, 5, user);
    sqlite3_bind_int64(st, 6, store__now());
    int s = sqlite3_step(st);
    rc = s == SQLITE_DONE ? STORE_OK : store__fail(db, s, "search put");
    sqlite3_finalize(st);
    return rc;
}

int store_search_get(int64_t design, int64_t step, char **candidates)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    *candidates = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(
        db, "SELECT candidates FROM searches WHERE design_id = ? AND step_id = ?", &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, design);
    sqlite3_bind_int64(st, 2, step);
    int s = sqlite3_step(st);
    if (s == SQLITE_ROW) {
        *candidates = store__dup_column(st, 0);
        rc = *candidates ? STORE_OK : STORE_ERROR;
    } else {
        rc = s == SQLITE_DONE ? STORE_NOTFOUND : store__fail(db, s, "search get");
    }
    sqlite3_finalize(st);
    return rc;
}
