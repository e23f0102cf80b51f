/*
 * Optimization jobs in SQLite: queueing, access-checked reads, cancel and pause for the
 * HTTP side; picking with a lease, per-generation progress and checkpoints fenced by the
 * lease token, and finishing (with the result step in the same transaction) for the
 * runner in server/jobs.
 */
#include <stdlib.h>
#include <string.h>

#include "store/internal.h"

#define JOB_COLS                                                                        \
    "j.id, j.team_id, j.user_id, j.design_id, j.step_id, j.state, j.priority,"          \
    " j.not_before, j.evals, j.seed, j.params, j.lease_token, j.progress,"              \
    " j.result_step, j.error, j.cancel_requested, j.pause_requested, j.created_at,"     \
    " j.updated_at, j.started_at, j.finished_at"

void store_job_release(struct store_job *j)
{
    free(j->params);
    free(j->progress);
    free(j->error);
    free(j->checkpoint);
    memset(j, 0, sizeof *j);
}

static int64_t col64(sqlite3_stmt *st, int c)
{
    return sqlite3_column_type(st, c) == SQLITE_NULL ? 0 : sqlite3_column_int64(st, c);
}

static int read_row(sqlite3_stmt *st, struct store_job *j, int blob_col)
{
    memset(j, 0, sizeof *j);
    j->id = col64(st, 0);
    j->team_id = col64(st, 1);
    j->user_id = col64(st, 2);
    j->design_id = col64(st, 3);
    j->step_id = col64(st, 4);
    store__copy_column(st, 5, j->state, sizeof j->state);
    j->priority = col64(st, 6);
    j->not_before = col64(st, 7);
    j->evals = col64(st, 8);
    j->seed = col64(st, 9);
    j->params = store__dup_column(st, 10);
    j->lease_token = col64(st, 11);
    j->progress = store__dup_column(st, 12);
    j->result_step = col64(st, 13);
    j->error = sqlite3_column_type(st, 14) == SQLITE_NULL ? NULL : store__dup_column(st, 14);
    j->cancel_requested = (int)col64(st, 15);
    j->pause_requested = (int)col64(st, 16);
    j->created_at = col64(st, 17);
    j->updated_at = col64(st, 18);
    j->started_at = col64(st, 19);
    j->finished_at = col64(st, 20);
    if (blob_col >= 0 && sqlite3_column_type(st, blob_col) == SQLITE_BLOB) {
        int n = sqlite3_column_bytes(st, blob_col);
        j->checkpoint = malloc((size_t)n + 1);
        if (!j->checkpoint)
            return STORE_ERROR;
        memcpy(j->checkpoint, sqlite3_column_blob(st, blob_col), (size_t)n);
        j->checkpoint_len = (size_t)n;
    }
    if (!j->params || !j->progress)
        return STORE_ERROR;
    return STORE_OK;
}

int store_job_create(int64_t team, int64_t user, int64_t design, int64_t step,
                     int64_t priority, int64_t not_before, int64_t evals, int64_t seed,
                     const char *params, struct store_job *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int64_t now = store__now();
    int rc = store__prepare(db,
                            "INSERT INTO jobs (team_id, user_id, design_id, step_id, priority,"
                            " not_before, evals, seed, params, created_at, updated_at)"
                            " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                            &st);
    if (rc != STORE_OK)
        return rc;
    int64_t v[] = {team, user, design, step, priority, not_before, evals, seed};
    for (int i = 0; i < 8; i++)
        sqlite3_bind_int64(st, i + 1, v[i]);
    sqlite3_bind_text(st, 9, params ? params : "{}", -1, SQLITE_STATIC);
    sqlite3_bind_int64(st, 10, now);
    sqlite3_bind_int64(st, 11, now);
    int s = sqlite3_step(st);
    sqlite3_finalize(st);
    if (s != SQLITE_DONE)
        return store__fail(db, s, "job create");
    return store_job_get(sqlite3_last_insert_rowid(db), 0, 0, out);
}

int store_job_get(int64_t job, int64_t user, int with_checkpoint, struct store_job *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    memset(out, 0, sizeof *out);
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(
        db,
        user ? "SELECT " JOB_COLS ", j.checkpoint, m.role FROM jobs j JOIN members m"
               " ON m.team_id = j.team_id AND m.user_id = ? WHERE j.id = ?"
             : "SELECT " JOB_COLS ", j.checkpoint, 0 FROM jobs j WHERE ? = 0 AND j.id = ?",
        &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, user);
    sqlite3_bind_int64(st, 2, job);
    int s = sqlite3_step(st);
    if (s == SQLITE_ROW) {
        rc = read_row(st, out, with_checkpoint ? 21 : -1);
        out->role = user ? (int)store_role_parse((const char *)sqlite3_column_text(st, 22))
                         : STORE_ROLE_NONE;
    } else {
        rc = s == SQLITE_DONE ? STORE_NOTFOUND : store__fail(db, s, "job get");
    }
    sqlite3_finalize(st);
    if (rc != STORE_OK)
        store_job_release(out);
    return rc;
}

int store_job_list(int64_t user, int64_t design,
                   int (*fn)(void *ctx, const struct store_job *j), void *ctx)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "SELECT " JOB_COLS " FROM jobs j JOIN members m ON m.team_id ="
                            " j.team_id AND m.user_id = ? WHERE (? = 0 OR j.design_id = ?)"
                            " ORDER BY j.id DESC LIMIT 500",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, user);
    sqlite3_bind_int64(st, 2, design);
    sqlite3_bind_int64(st, 3, design);
    int s;
    while ((s = sqlite3_step(st)) == SQLITE_ROW) {
        struct store_job j;
        rc = read_row(st, &j, -1);
        if (rc == STORE_OK && fn(ctx, &j) != 0)
            rc = STORE_ERROR;
        store_job_release(&j);
        if (rc != STORE_OK)
            break;
    }
    if (rc == STORE_OK && s != SQLITE_DONE)
        rc = store__fail(db, s, "job list");
    sqlite3_finalize(st);
    return rc;
}

/* Run one statement with int64 parameters; *changes gets sqlite3_changes(). */
static int exec64(sqlite3 *db, const char *sql, const int64_t *v, int n, int *changes,
                  const char *what)
{
    sqlite3_stmt *st = NULL;
    int rc = store__prepare(db, sql, &st);
    if (rc != STORE_OK)
        return rc;
    for (int i = 0; i < n; i++)
        sqlite3_bind_int64(st, i + 1, v[i]);
    int s = sqlite3_step(st);
    sqlite3_finalize(st);
    if (s != SQLITE_DONE)
        return store__fail(db, s, what);
    if (changes)
        *changes = sqlite3_changes(db);
    return STORE_OK;
}

int store_job_request(int64_t job, enum store_job_request what)
{
    sqlite3 *db = store_db();
    if (!db || store__begin(db) != STORE_OK)
        return STORE_ERROR;
    int64_t now = store__now(), v[] = {now, job};
    int changed = 0, rc;
    switch (what) {
    case STORE_JOB_CANCEL:
        /* Queued or paused: cancelled at once. Running: the worker stops next generation. */
        rc = exec64(db,
                    "UPDATE jobs SET state = 'cancelled', finished_at = ?1, updated_at = ?1"
                    " WHERE id = ?2 AND state IN ('queued', 'paused')",
                    v, 2, &changed, "job cancel");
        if (rc == STORE_OK && !changed)
            rc = exec64(db,
                        "UPDATE jobs SET cancel_requested = 1, updated_at = ?1 WHERE id = ?2"
                        " AND state = 'running'",
                        v, 2, &changed, "job cancel");
        break;
    case STORE_JOB_PAUSE:
        rc = exec64(db,
                    "UPDATE jobs SET state = 'paused', updated_at = ?1 WHERE id = ?2 AND"
                    " state = 'queued'",
                    v, 2, &changed, "job pause");
        if (rc == STORE_OK && !changed)
            rc = exec64(db,
                        "UPDATE jobs SET pause_requested = 1, updated_at = ?1 WHERE id = ?2"
                        " AND state = 'running'",
                        v, 2, &changed, "job pause");
        break;
    case STORE_JOB_RESUME:
    default:
        rc = exec64(db,
                    "UPDATE jobs SET state = 'queued', pause_requested = 0, updated_at = ?1"
                    " WHERE id = ?2 AND state = 'paused'",
                    v, 2, &changed, "job resume");
        if (rc == STORE_OK && !changed)
            rc = exec64(db,
                        "UPDATE jobs SET pause_requested = 0, updated_at = ?1 WHERE id = ?2"
                        " AND state IN ('queued', 'running')",
                        v, 2, &changed, "job resume");
        break;
    }
    if (rc == STORE_OK && !changed)
        rc = STORE_CONFLICT; /* already finished */
    if (rc == STORE_OK)
        return store__commit(db);
    store__rollback(db);
    return rc;
}

/* ------------------------------------------------------------------------------------ */
/* The runner's side                                                                    */
/* ------------------------------------------------------------------------------------ */

int store_job_pick(int64_t now, const char *owner, int64_t lease_s, int64_t *job,
                   int64_t *token)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db || store__begin(db) != STORE_OK)
        return STORE_ERROR;
    /* Runnable: queued, or running under a lease that expired (its worker died).
     * Fair across teams: fewest running first, then the team that started a job
     * longest ago (round robin), then priority and age. */
    int rc = store__prepare(
        db,
        "SELECT j.id, j.lease_token FROM jobs j WHERE (j.state = 'queued' OR (j.state ="
        " 'running' AND j.lease_expires < ?1)) AND j.not_before <= ?1 AND"
        " j.cancel_requested = 0 AND j.pause_requested = 0 AND (j.lease_owner IS NULL OR"
        " j.lease_owner != ?2) ORDER BY"
        " (SELECT COUNT(*) FROM jobs r WHERE r.team_id = j.team_id AND r.state = 'running'"
        "  AND r.lease_expires >= ?1) ASC,"
        " COALESCE((SELECT MAX(s.started_at) FROM jobs s WHERE s.team_id = j.team_id), 0)"
        " ASC, j.priority DESC, j.created_at ASC, j.id ASC LIMIT 1",
        &st);
    if (rc != STORE_OK) {
        store__rollback(db);
        return rc;
    }
    sqlite3_bind_int64(st, 1, now);
    sqlite3_bind_text(st, 2, owner, -1, SQLITE_STATIC);
    int s = sqlite3_step(st);
    int64_t id = 0, old = 0;
    if (s == SQLITE_ROW) {
        id = sqlite3_column_int64(st, 0);
        old = sqlite3_column_int64(st, 1);
    }
    sqlite3_finalize(st);
    if (s != SQLITE_ROW) {
        store__rollback(db);
        return s == SQLITE_DONE ? STORE_NOTFOUND : store__fail(db, s, "job pick");
    }
    rc = store__prepare(db,
                        "UPDATE jobs SET state = 'running', lease_owner = ?, lease_token ="
                        " lease_token + 1, lease_expires = ?, started_at ="
                        " COALESCE(started_at, ?), updated_at = ? WHERE id = ? AND"
                        " lease_token = ?",
                        &st);
    if (rc == STORE_OK) {
        sqlite3_bind_text(st, 1, owner, -1, SQLITE_STATIC);
        sqlite3_bind_int64(st, 2, now + lease_s);
        sqlite3_bind_int64(st, 3, now);
        sqlite3_bind_int64(st, 4, now);
        sqlite3_bind_int64(st, 5, id);
        sqlite3_bind_int64(st, 6, old);
        s = sqlite3_step(st);
        sqlite3_finalize(st);
        rc = s == SQLITE_DONE && sqlite3_changes(db) == 1 ? STORE_OK
             : s == SQLITE_DONE                           ? STORE_CONFLICT
                                                          : store__fail(db, s, "job lease");
    }
    if (rc == STORE_OK && (rc = store__commit(db)) == STORE_OK) {
        *job = id;
        *token = old + 1;
        return STORE_OK;
    }
    store__rollback(db);
    return rc;
}

int store_job_progress(int64_t job, int64_t token, const char *progress, const void *blob,
                       size_t n, int64_t now, int64_t lease_s, int *cancel, int *pause)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "UPDATE jobs SET progress = ?, checkpoint = ?, checkpoint_at = ?,"
                            " lease_expires = ?, updated_at = ? WHERE id = ? AND lease_token"
                            " = ? AND state = 'running' RETURNING cancel_requested,"
                            " pause_requested",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_text(st, 1, progress, -1, SQLITE_STATIC);
    if (blob)
        sqlite3_bind_blob(st, 2, blob, (int)n, SQLITE_STATIC);
    else
        sqlite3_bind_null(st, 2);
    sqlite3_bind_int64(st, 3, now);
    sqlite3_bind_int64(st, 4, now + lease_s);
    sqlite3_bind_int64(st, 5, now);
    sqlite3_bind_int64(st, 6, job);
    sqlite3_bind_int64(st, 7, token);
    int s = sqlite3_step(st);
    if (s == SQLITE_ROW) {
        *cancel = sqlite3_column_int(st, 0);
        *pause = sqlite3_column_int(st, 1);
        s = sqlite3_step(st);
    } else if (s == SQLITE_DONE) {
        rc = STORE_CONFLICT; /* the lease was taken over, or the job is no longer running */
    }
    sqlite3_finalize(st);
    if (s != SQLITE_DONE)
        return store__fail(db, s, "job progress");
    return rc;
}

int store_job_finish(int64_t job, int64_t token, const char *state, const char *progress,
                     const char *error, const char *assembly, const char *motors,
                     const char *summary, int64_t *result_step)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db || store__begin(db) != STORE_OK)
        return STORE_ERROR;
    int64_t now = store__now(), step = 0;
    struct store_job j;
    int rc = store__prepare(db,
                            "SELECT design_id, step_id, user_id FROM jobs WHERE id = ? AND"
                            " lease_token = ? AND state = 'running'",
                            &st);
    if (rc != STORE_OK)
        goto fail;
    sqlite3_bind_int64(st, 1, job);
    sqlite3_bind_int64(st, 2, token);
    int s = sqlite3_step(st);
    memset(&j, 0, sizeof j);
    if (s == SQLITE_ROW) {
        j.design_id = sqlite3_column_int64(st, 0);
        j.step_id = sqlite3_column_int64(st, 1);
        j.user_id = sqlite3_column_int64(st, 2);
    }
    sqlite3_finalize(st);
    if (s != SQLITE_ROW) {
        rc = s == SQLITE_DONE ? STORE_CONFLICT : store__fail(db, s, "job finish");
        goto fail;
    }
    if (assembly) {
        /* The result is a new step under the job's step; it becomes current only if
         * nobody moved the design meanwhile. Every change bumps the version. */
        rc = store__prepare(db,
                            "INSERT INTO steps (design_id, parent_id, kind, assembly,"
                            " motors_remaining, summary, created_at, created_by) VALUES"
                            " (?, ?, 'optimize', ?, ?, ?, ?, ?)",
                            &st);
        if (rc != STORE_OK)
            goto fail;
        sqlite3_bind_int64(st, 1, j.design_id);
        sqlite3_bind_int64(st, 2, j.step_id);
        sqlite3_bind_text(st, 3, assembly, -1, SQLITE_STATIC);
        sqlite3_bind_text(st, 4, motors ? motors : "[]", -1, SQLITE_STATIC);
        sqlite3_bind_text(st, 5, summary ? summary : "{}", -1, SQLITE_STATIC);
        sqlite3_bind_int64(st, 6, now);
        sqlite3_bind_int64(st, 7, j.user_id);
        s = sqlite3_step(st);
        sqlite3_finalize(st);
        if (s != SQLITE_DONE) {
            rc = store__fail(db, s, "job result step");
            goto fail;
        }
        step = sqlite3_last_insert_rowid(db);
        int64_t v[] = {step, now, j.design_id, j.step_id};
        rc = exec64(db,
                    "UPDATE designs SET version = version + 1, updated_at = ?2,"
                    " current_step = CASE WHEN current_step = ?4 THEN ?1 ELSE current_step"
                    " END WHERE id = ?3",
                    v, 4, NULL, "job result design");
        if (rc != STORE_OK)
            goto fail;
    }
    rc = store__prepare(db,
                        "UPDATE jobs SET state = ?, progress = COALESCE(?, progress), error"
                        " = ?, result_step = ?, finished_at = ?, updated_at = ?, lease_owner"
                        " = NULL, lease_expires = NULL WHERE id = ? AND lease_token = ?",
                        &st);
    if (rc != STORE_OK)
        goto fail;
    sqlite3_bind_text(st, 1, state, -1, SQLITE_STATIC);
    if (progress)
        sqlite3_bind_text(st, 2, progress, -1, SQLITE_STATIC);
    else
        sqlite3_bind_null(st, 2);
    if (error)
        sqlite3_bind_text(st, 3, error, -1, SQLITE_STATIC);
    else
        sqlite3_bind_null(st, 3);
    if (step)
        sqlite3_bind_int64(st, 4, step);
    else
        sqlite3_bind_null(st, 4);
    int terminal = strcmp(state, "queued") != 0 && strcmp(state, "paused") != 0;
    if (terminal)
        sqlite3_bind_int64(st, 5, now);
    else
        sqlite3_bind_null(st, 5);
    sqlite3_bind_int64(st, 6, now);
    sqlite3_bind_int64(st, 7, job);
    sqlite3_bind_int64(st, 8, token);
    s = sqlite3_step(st);
    sqlite3_finalize(st);
    if (s != SQLITE_DONE) {
        rc = store__fail(db, s, "job finish");
        goto fail;
    }
    if ((rc = store__commit(db)) != STORE_OK)
        goto fail;
    if (result_step)
        *result_step = step;
    return STORE_OK;
fail:
    store__rollback(db);
    return rc;
}

int store_job_release_leases(const char *owner)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "UPDATE jobs SET state = 'queued', lease_owner = NULL,"
                            " lease_expires = NULL, updated_at = ? WHERE state = 'running'"
                            " AND lease_owner = ?",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, store__now());
    sqlite3_bind_text(st, 2, owner, -1, SQLITE_STATIC);
    int s = sqlite3_step(st);
    sqlite3_finalize(st);
    return s == SQLITE_DONE ? STORE_OK : store__fail(db, s, "job release");
}
