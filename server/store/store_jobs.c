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
    " j.updated_at, j.started_at, j.finished_at, j.slurm_job, j.slurm_state,"          \
    " j.slurm_failures, j.lease_expires"

/* Columns after JOB_COLS: the checkpoint, then the caller's role. */
#define COL_CHECKPOINT 25
#define COL_ROLE       26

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
    j->slurm_job = col64(st, 21);
    store__copy_column(st, 22, j->slurm_state, sizeof j->slurm_state);
    j->slurm_failures = col64(st, 23);
    j->lease_expires = col64(st, 24);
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

/* Call `fn` for every job row of `st` (the JOB_COLS), then finalize it. */
static int each_job(sqlite3 *db, sqlite3_stmt *st,
                    int (*fn)(void *ctx, const struct store_job *j), void *ctx,
                    const char *what)
{
    int rc = STORE_OK, s;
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
        rc = store__fail(db, s, what);
    sqlite3_finalize(st);
    return rc;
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
        rc = read_row(st, out, with_checkpoint ? COL_CHECKPOINT : -1);
        out->role = user ? (int)store_role_parse(
                               (const char *)sqlite3_column_text(st, COL_ROLE))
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
    return each_job(db, st, fn, ctx, "job list");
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
                        " COALESCE(started_at, ?), updated_at = ?, runner_hash = NULL,"
                        " slurm_job = NULL, slurm_state = NULL WHERE id = ? AND"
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
                            "UPDATE jobs SET progress = ?, checkpoint = COALESCE(?, checkpoint),"
                            " checkpoint_at = ?,"
                            " lease_expires = ?, updated_at = ?, slurm_failures = 0 WHERE id"
                            " = ? AND lease_token"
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
                        " = NULL, lease_expires = NULL, runner_hash = NULL WHERE id = ? AND"
                        " lease_token = ?",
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
    if (!db || store__begin(db) != STORE_OK)
        return STORE_ERROR;
    sqlite3_stmt *st = NULL;
    /* A Slurm batch run goes on without us: leave it to the next daemon to adopt. */
    static const char *const sql[] = {
        "UPDATE jobs SET lease_owner = NULL, lease_expires = 0, updated_at = ?1 WHERE"
        " state = 'running' AND lease_owner = ?2 AND slurm_job IS NOT NULL",
        "UPDATE jobs SET state = 'queued', lease_owner = NULL, lease_expires = NULL,"
        " runner_hash = NULL, updated_at = ?1 WHERE state = 'running' AND lease_owner = ?2",
    };
    for (int i = 0; i < 2; i++) {
        int rc = store__prepare(db, sql[i], &st);
        if (rc != STORE_OK) {
            store__rollback(db);
            return rc;
        }
        sqlite3_bind_int64(st, 1, store__now());
        sqlite3_bind_text(st, 2, owner, -1, SQLITE_STATIC);
        int s = sqlite3_step(st);
        sqlite3_finalize(st);
        if (s != SQLITE_DONE) {
            store__rollback(db);
            return store__fail(db, s, "job release");
        }
    }
    return store__commit(db);
}

/* ------------------------------------------------------------------------------------ */
/* The Slurm executor's side                                                            */
/* ------------------------------------------------------------------------------------ */

/* The values a fenced statement may name; each is bound only if the SQL uses it. */
struct fence_args {
    const char *owner, *state; /* NULL binds NULL */
    const uint8_t *hash;       /* 32 bytes */
    int64_t slurm_job, now, lease_s;
};

static void bind_named_int(sqlite3_stmt *st, const char *name, int64_t v)
{
    int i = sqlite3_bind_parameter_index(st, name);
    if (i > 0)
        sqlite3_bind_int64(st, i, v);
}

static void bind_named_text(sqlite3_stmt *st, const char *name, const char *v)
{
    int i = sqlite3_bind_parameter_index(st, name);
    if (i > 0 && v)
        sqlite3_bind_text(st, i, v, -1, SQLITE_STATIC);
    else if (i > 0)
        sqlite3_bind_null(st, i);
}

/* Run an UPDATE fenced by :job and :token (and whatever else of `a` it names);
 * STORE_CONFLICT when it changed nothing. */
static int fenced(const char *sql, int64_t job, int64_t token, const struct fence_args *a,
                  const char *what)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db, sql, &st);
    if (rc != STORE_OK)
        return rc;
    bind_named_int(st, ":job", job);
    bind_named_int(st, ":token", token);
    bind_named_text(st, ":owner", a->owner);
    bind_named_text(st, ":state", a->state);
    int hi = sqlite3_bind_parameter_index(st, ":hash");
    if (hi > 0)
        sqlite3_bind_blob(st, hi, a->hash, 32, SQLITE_STATIC);
    bind_named_int(st, ":slurm_job", a->slurm_job);
    bind_named_int(st, ":now", a->now);
    bind_named_int(st, ":expires", a->now + a->lease_s);
    int s = sqlite3_step(st);
    sqlite3_finalize(st);
    if (s != SQLITE_DONE)
        return store__fail(db, s, what);
    return sqlite3_changes(db) == 1 ? STORE_OK : STORE_CONFLICT;
}

int store_job_runner_set(int64_t job, int64_t token, const uint8_t hash[32])
{
    struct fence_args a = {.hash = hash, .now = store__now()};
    return fenced("UPDATE jobs SET runner_hash = :hash, slurm_job = NULL, slurm_state ="
                  " NULL, updated_at = :now WHERE id = :job AND lease_token = :token AND"
                  " state = 'running'",
                  job, token, &a, "job runner");
}

int store_job_slurm_set(int64_t job, int64_t token, int64_t slurm_job, const char *state)
{
    struct fence_args a = {.slurm_job = slurm_job, .state = state, .now = store__now()};
    return fenced("UPDATE jobs SET slurm_job = :slurm_job, slurm_state = :state, updated_at"
                  " = :now WHERE id = :job AND lease_token = :token AND state = 'running'",
                  job, token, &a, "job slurm id");
}

int store_job_slurm_touch(int64_t job, int64_t token, const char *state, int64_t now,
                          int64_t lease_s)
{
    struct fence_args a = {.state = state, .now = now, .lease_s = lease_s};
    return fenced("UPDATE jobs SET slurm_state = COALESCE(:state, slurm_state),"
                  " lease_expires = :expires WHERE id = :job AND lease_token = :token AND"
                  " state = 'running'",
                  job, token, &a, "job slurm touch");
}

int store_job_slurm_list(const char *owner, int64_t now,
                         int (*fn)(void *ctx, const struct store_job *j), void *ctx)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(
        db,
        owner ? "SELECT " JOB_COLS " FROM jobs j WHERE j.state = 'running' AND j.slurm_job"
                " IS NOT NULL AND j.lease_owner = :owner ORDER BY j.id"
              : "SELECT " JOB_COLS " FROM jobs j WHERE j.state = 'running' AND j.slurm_job"
                " IS NOT NULL AND (j.lease_owner IS NULL OR j.lease_expires IS NULL OR"
                " j.lease_expires < :now) ORDER BY j.id",
        &st);
    if (rc != STORE_OK)
        return rc;
    bind_named_text(st, ":owner", owner);
    bind_named_int(st, ":now", now);
    return each_job(db, st, fn, ctx, "job slurm list");
}

int store_job_adopt(int64_t job, int64_t token, const char *owner, int64_t now,
                    int64_t lease_s)
{
    struct fence_args a = {.owner = owner, .now = now, .lease_s = lease_s};
    return fenced("UPDATE jobs SET lease_owner = :owner, lease_expires = :expires,"
                  " updated_at = :now WHERE id = :job AND lease_token = :token AND state ="
                  " 'running' AND slurm_job IS NOT NULL AND (lease_owner IS NULL OR"
                  " lease_expires IS NULL OR lease_expires < :now)",
                  job, token, &a, "job adopt");
}

int store_job_relaunch(int64_t job, int64_t token, int64_t now, int64_t lease_s,
                       int64_t *new_token)
{
    struct fence_args a = {.now = now, .lease_s = lease_s};
    int rc = fenced("UPDATE jobs SET lease_token = lease_token + 1, slurm_failures ="
                    " slurm_failures + 1, runner_hash = NULL, slurm_job = NULL, slurm_state"
                    " = NULL, lease_expires = :expires, updated_at = :now WHERE id = :job"
                    " AND lease_token = :token AND state = 'running'",
                    job, token, &a, "job relaunch");
    if (rc == STORE_OK)
        *new_token = token + 1;
    return rc;
}

int store_job_runner_get(int64_t job, const uint8_t hash[32], int with_checkpoint,
                         struct store_job *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    memset(out, 0, sizeof *out);
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "SELECT " JOB_COLS ", j.checkpoint FROM jobs j WHERE j.id = ? AND"
                            " j.runner_hash = ? AND j.state = 'running'",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, job);
    sqlite3_bind_blob(st, 2, hash, 32, SQLITE_STATIC);
    int s = sqlite3_step(st);
    if (s == SQLITE_ROW)
        rc = read_row(st, out, with_checkpoint ? COL_CHECKPOINT : -1);
    else
        rc = s == SQLITE_DONE ? STORE_NOTFOUND : store__fail(db, s, "job runner get");
    sqlite3_finalize(st);
    if (rc != STORE_OK)
        store_job_release(out);
    return rc;
}
