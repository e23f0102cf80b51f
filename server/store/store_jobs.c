/*
 * Optimization jobs in SQLite: queueing, access-checked reads, cancel and pause for the
 * HTTP side; picking with a lease, per-generation progress and checkpoints fenced by the
 * lease token, and finishing (with the result step in the same transaction) for the
 * job table in server/jobs and its executors.
 */
#include <stdlib.h>
#include <string.h>

#include "store/internal.h"

/* A job row's columns, their format (internal.h) and their destinations in `j`. */
#define JOB_COLS                                                                        \
    "j.id, j.team_id, j.user_id, j.design_id, j.step_id, j.state, j.priority,"          \
    " j.not_before, j.evals, j.seed, j.params, j.lease_token, j.progress,"              \
    " j.result_step, j.error, j.cancel_requested, j.pause_requested, j.created_at,"     \
    " j.updated_at, j.started_at, j.finished_at, j.slurm_job, j.slurm_state,"          \
    " j.slurm_failures, j.lease_expires"
#define JOB_FMT "iiiiisiiiiSiSizddiiiiisii"
#define JOB_OUT(j)                                                                       \
    &(j)->id, &(j)->team_id, &(j)->user_id, &(j)->design_id, &(j)->step_id, (j)->state,  \
        sizeof(j)->state, &(j)->priority, &(j)->not_before, &(j)->evals, &(j)->seed,     \
        &(j)->params, &(j)->lease_token, &(j)->progress, &(j)->result_step, &(j)->error, \
        &(j)->cancel_requested, &(j)->pause_requested, &(j)->created_at,                 \
        &(j)->updated_at, &(j)->started_at, &(j)->finished_at, &(j)->slurm_job,          \
        (j)->slurm_state, sizeof(j)->slurm_state, &(j)->slurm_failures,                  \
        &(j)->lease_expires
/* The checkpoint column after JOB_COLS: format "B", destinations when `with` is set. */
#define CHECKPOINT_OUT(j, with) (with) ? &(j)->checkpoint : NULL, &(j)->checkpoint_len

/* The fence of every write of a run: its job, still running under its lease token. */
#define FENCE " WHERE id = ?1 AND lease_token = ?2 AND state = 'running'"

void store_job_release(struct store_job *j)
{
    free(j->params);
    free(j->progress);
    free(j->error);
    free(j->checkpoint);
    memset(j, 0, sizeof *j);
}

/* Call `fn` for every job row of `q` (the JOB_COLS), then finalize it; STORE_ERROR when
 * `fn` asks to stop. */
static int each_job(struct store_stmt *q, int (*fn)(void *ctx, const struct store_job *j),
                    void *ctx)
{
    struct store_job j;
    memset(&j, 0, sizeof j);
    while (store__next(q, JOB_FMT, JOB_OUT(&j))) {
        int stop = fn(ctx, &j);
        store_job_release(&j);
        if (stop) {
            q->rc = STORE_ERROR;
            break;
        }
    }
    return store__end(q);
}

int store_job_create(int64_t team, int64_t user, int64_t design, int64_t step,
                     int64_t priority, int64_t not_before, int64_t evals, int64_t seed,
                     const char *params, struct store_job *out)
{
    int rc =
        store__exec(STORE_OK, "job create",
                    "INSERT INTO jobs (team_id, user_id, design_id, step_id, priority,"
                    " not_before, evals, seed, params, created_at, updated_at)"
                    " VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?10)",
                    "iiiiiiiiti", team, user, design, step, priority, not_before, evals,
                    seed, params ? params : "{}", store__now());
    if (rc != STORE_OK) {
        memset(out, 0, sizeof *out);
        return rc;
    }
    return store_job_get(store__last_id(), 0, 0, out);
}

int store_job_get(int64_t job, int64_t user, int with_checkpoint, struct store_job *out)
{
    enum store_role role = STORE_ROLE_NONE;
    memset(out, 0, sizeof *out);
    int rc = store__get(
        "job get",
        user ? "SELECT " JOB_COLS ", j.checkpoint, m.role FROM jobs j"
               STORE_MEMBER_OF("j.team_id") " WHERE j.id = ?"
             : "SELECT " JOB_COLS ", j.checkpoint, NULL FROM jobs j WHERE ? = 0 AND"
               " j.id = ?",
        "ii", user, job, JOB_FMT "Br", JOB_OUT(out), CHECKPOINT_OUT(out, with_checkpoint),
        &role);
    out->role = (int)role;
    if (rc != STORE_OK)
        store_job_release(out);
    return rc;
}

int store_job_list(int64_t user, int64_t design,
                   int (*fn)(void *ctx, const struct store_job *j), void *ctx)
{
    struct store_stmt q;
    store__query(&q, "job list",
                 "SELECT " JOB_COLS " FROM jobs j" STORE_MEMBER_OF("j.team_id")
                 " WHERE (?2 = 0 OR j.design_id = ?2)"
                 " ORDER BY j.id DESC LIMIT 500",
                 "ii", user, design);
    return each_job(&q, fn, ctx);
}

void store_job_counts(int64_t *queued, int64_t *running)
{
    *queued = *running = 0;
    store__get("job counts",
               "SELECT count(*) FILTER (WHERE state = 'queued'),"
               " count(*) FILTER (WHERE state = 'running') FROM jobs",
               "", "ii", queued, running);
}

int store_job_request(int64_t job, enum store_job_request what)
{
    /* First what applies at once to a job that is not running; else the request its
     * worker honours after the current generation. */
    static const char *const name[] = {"job cancel", "job pause", "job resume"};
    static const char *const now_sql[] = {
        "UPDATE jobs SET state = 'cancelled', finished_at = ?1, updated_at = ?1"
        " WHERE id = ?2 AND state IN ('queued', 'paused')",
        "UPDATE jobs SET state = 'paused', updated_at = ?1 WHERE id = ?2 AND"
        " state = 'queued'",
        "UPDATE jobs SET state = 'queued', pause_requested = 0, updated_at = ?1"
        " WHERE id = ?2 AND state = 'paused'",
    };
    static const char *const later_sql[] = {
        "UPDATE jobs SET cancel_requested = 1, updated_at = ?1 WHERE id = ?2"
        " AND state = 'running'",
        "UPDATE jobs SET pause_requested = 1, updated_at = ?1 WHERE id = ?2"
        " AND state = 'running'",
        "UPDATE jobs SET pause_requested = 0, updated_at = ?1 WHERE id = ?2"
        " AND state IN ('queued', 'running')",
    };
    int i = what == STORE_JOB_CANCEL ? 0 : what == STORE_JOB_PAUSE ? 1 : 2;
    int64_t now = store__now();
    int rc = store__begin();
    if (rc != STORE_OK)
        return rc;
    rc = store__exec(STORE_NOTFOUND, name[i], now_sql[i], "ii", now, job);
    if (rc == STORE_NOTFOUND) /* STORE_CONFLICT: already finished */
        rc = store__exec(STORE_CONFLICT, name[i], later_sql[i], "ii", now, job);
    return store__commit(rc);
}

/* ------------------------------------------------------------------------------------ */
/* The job table's side                                                                 */
/* ------------------------------------------------------------------------------------ */

int store_job_pick(int64_t now, const char *owner, int64_t lease_s, int64_t *job,
                   int64_t *token)
{
    int64_t id = 0, old = 0;
    int rc = store__begin();
    if (rc != STORE_OK)
        return rc;
    /* Runnable: queued, or running under a lease that expired (its worker died).
     * Fair across teams: fewest running first, then the team that started a job
     * longest ago (round robin), then priority and age. */
    rc = store__get(
        "job pick",
        "SELECT j.id, j.lease_token FROM jobs j WHERE (j.state = 'queued' OR (j.state ="
        " 'running' AND j.lease_expires < ?1)) AND j.not_before <= ?1 AND"
        " j.cancel_requested = 0 AND j.pause_requested = 0 AND (j.lease_owner IS NULL OR"
        " j.lease_owner != ?2) ORDER BY"
        " (SELECT COUNT(*) FROM jobs r WHERE r.team_id = j.team_id AND"
        "  r.state = 'running' AND r.lease_expires >= ?1) ASC,"
        " COALESCE((SELECT MAX(s.started_at) FROM jobs s WHERE s.team_id = j.team_id), 0)"
        " ASC, j.priority DESC, j.created_at ASC, j.id ASC LIMIT 1",
        "it", now, owner, "ii", &id, &old);
    if (rc == STORE_OK)
        rc = store__exec(
            STORE_CONFLICT, "job lease",
            "UPDATE jobs SET state = 'running', lease_owner = ?1, lease_token ="
            " lease_token + 1, lease_expires = ?2, started_at ="
            " COALESCE(started_at, ?3), updated_at = ?3, runner_hash = NULL,"
            " slurm_job = NULL, slurm_state = NULL WHERE id = ?4 AND"
            " lease_token = ?5",
            "tiiii", owner, now + lease_s, now, id, old);
    rc = store__commit(rc);
    if (rc == STORE_OK) {
        *job = id;
        *token = old + 1;
    }
    return rc;
}

int store_job_progress(int64_t job, int64_t token, const char *progress, const void *blob,
                       size_t n, int64_t now, int64_t lease_s, int *cancel, int *pause)
{
    int rc = store__get(
        "job progress",
        "UPDATE jobs SET progress = ?3, checkpoint = COALESCE(?4, checkpoint),"
        " checkpoint_at = ?5, lease_expires = ?6, updated_at = ?5,"
        " slurm_failures = 0" FENCE " RETURNING cancel_requested, pause_requested",
        "iitbii", job, token, progress, blob, n, now, now + lease_s, "dd", cancel, pause);
    /* No row: the lease was taken over, or the job is no longer running. */
    return rc == STORE_NOTFOUND ? STORE_CONFLICT : rc;
}

int store_job_finish(int64_t job, int64_t token, const char *state, const char *progress,
                     const char *error, const char *assembly, const char *motors,
                     const char *summary, int64_t *result_step)
{
    int64_t now = store__now(), step = 0, design = 0, parent = 0, user = 0;
    int rc = store__begin();
    if (rc != STORE_OK)
        return rc;
    rc = store__get("job finish", "SELECT design_id, step_id, user_id FROM jobs" FENCE,
                    "ii", job, token, "iii", &design, &parent, &user);
    if (rc == STORE_NOTFOUND)
        rc = STORE_CONFLICT;
    /* The result is a new step under the job's step; it becomes current only if nobody
     * moved the design meanwhile. Every change bumps the version. */
    if (rc == STORE_OK && assembly)
        rc = store__step_insert(design, parent, "optimize", assembly, motors, summary,
                                user, now, &step);
    if (rc == STORE_OK && assembly)
        rc = store__exec(STORE_OK, "job result design",
                         "UPDATE designs SET version = version + 1, updated_at = ?2,"
                         " current_step = CASE WHEN current_step = ?4 THEN ?1 ELSE"
                         " current_step END WHERE id = ?3",
                         "iiii", step, now, design, parent);
    int terminal = strcmp(state, "queued") != 0 && strcmp(state, "paused") != 0;
    if (rc == STORE_OK)
        rc = store__exec(
            STORE_OK, "job finish",
            "UPDATE jobs SET state = ?3, progress = COALESCE(?4, progress),"
            " error = ?5, result_step = ?6, finished_at = ?7, updated_at = ?8,"
            " lease_owner = NULL, lease_expires = NULL, runner_hash = NULL"
            " WHERE id = ?1 AND lease_token = ?2",
            "iitttIIi", job, token, state, progress, error, step, terminal ? now : 0,
            now);
    rc = store__commit(rc);
    if (rc == STORE_OK && result_step)
        *result_step = step;
    return rc;
}

int store_job_release_leases(const char *owner)
{
    /* A Slurm batch run goes on without us: leave it to the next daemon to adopt. */
    static const char *const sql[] = {
        "UPDATE jobs SET lease_owner = NULL, lease_expires = 0, updated_at = ?1 WHERE"
        " state = 'running' AND lease_owner = ?2 AND slurm_job IS NOT NULL",
        "UPDATE jobs SET state = 'queued', lease_owner = NULL, lease_expires = NULL,"
        " runner_hash = NULL, updated_at = ?1 WHERE state = 'running' AND lease_owner = ?2",
    };
    int rc = store__begin();
    for (int i = 0; i < 2 && rc == STORE_OK; i++)
        rc = store__exec(STORE_OK, "job release", sql[i], "it", store__now(), owner);
    return store__commit(rc);
}

int store_job_reclaim(int (*gone)(void *ctx, int64_t job, const char *owner), void *ctx)
{
    struct store_stmt q;
    int64_t ids[256], id;
    char owner[128];
    int n = 0;
    store__query(&q, "job reclaim",
                 "SELECT id, lease_owner FROM jobs WHERE state = 'running'"
                 " AND lease_owner IS NOT NULL",
                 "");
    while (n < 256 && store__next(&q, "is", &id, owner, sizeof owner))
        if (gone(ctx, id, owner))
            ids[n++] = id;
    int rc = store__end(&q);
    for (int i = 0; i < n && rc == STORE_OK; i++)
        rc = store__exec(STORE_OK, "job reclaim",
                         "UPDATE jobs SET lease_expires = 0, lease_owner = NULL WHERE"
                         " id = ? AND state = 'running'",
                         "i", ids[i]);
    return rc;
}

/* ------------------------------------------------------------------------------------ */
/* The Slurm executor's side                                                            */
/* ------------------------------------------------------------------------------------ */

int store_job_runner_set(int64_t job, int64_t token, const uint8_t hash[32])
{
    return store__exec(STORE_CONFLICT, "job runner",
                       "UPDATE jobs SET runner_hash = ?3, slurm_job = NULL, slurm_state ="
                       " NULL, updated_at = ?4" FENCE,
                       "iibi", job, token, hash, (size_t)32, store__now());
}

int store_job_slurm_set(int64_t job, int64_t token, int64_t slurm_job, const char *state)
{
    return store__exec(
        STORE_CONFLICT, "job slurm id",
        "UPDATE jobs SET slurm_job = ?3, slurm_state = ?4, updated_at = ?5" FENCE,
        "iiiti", job, token, slurm_job, state, store__now());
}

int store_job_slurm_touch(int64_t job, int64_t token, const char *state, int64_t now,
                          int64_t lease_s)
{
    return store__exec(STORE_CONFLICT, "job slurm touch",
                       "UPDATE jobs SET slurm_state = COALESCE(?3, slurm_state),"
                       " lease_expires = ?4" FENCE,
                       "iiti", job, token, state, now + lease_s);
}

int store_job_slurm_list(const char *owner, int64_t now,
                         int (*fn)(void *ctx, const struct store_job *j), void *ctx)
{
    struct store_stmt q;
    if (owner)
        store__query(&q, "job slurm list",
                     "SELECT " JOB_COLS " FROM jobs j WHERE j.state = 'running' AND"
                     " j.slurm_job IS NOT NULL AND j.lease_owner = ? ORDER BY j.id",
                     "t", owner);
    else
        store__query(&q, "job slurm list",
                     "SELECT " JOB_COLS " FROM jobs j WHERE j.state = 'running' AND"
                     " j.slurm_job IS NOT NULL AND (j.lease_owner IS NULL OR"
                     " j.lease_expires IS NULL OR j.lease_expires < ?) ORDER BY j.id",
                     "i", now);
    return each_job(&q, fn, ctx);
}

int store_job_adopt(int64_t job, int64_t token, const char *owner, int64_t now,
                    int64_t lease_s)
{
    return store__exec(STORE_CONFLICT, "job adopt",
                       "UPDATE jobs SET lease_owner = ?3, lease_expires = ?4,"
                       " updated_at = ?5" FENCE " AND slurm_job IS NOT NULL AND"
                       " (lease_owner IS NULL OR lease_expires IS NULL OR"
                       " lease_expires < ?5)",
                       "iitii", job, token, owner, now + lease_s, now);
}

int store_job_relaunch(int64_t job, int64_t token, int64_t now, int64_t lease_s,
                       int64_t *new_token)
{
    int rc = store__exec(STORE_CONFLICT, "job relaunch",
                         "UPDATE jobs SET lease_token = lease_token + 1, slurm_failures ="
                         " slurm_failures + 1, runner_hash = NULL, slurm_job = NULL,"
                         " slurm_state = NULL, lease_expires = ?3, updated_at = ?4" FENCE,
                         "iiii", job, token, now + lease_s, now);
    if (rc == STORE_OK)
        *new_token = token + 1;
    return rc;
}

int store_job_runner_get(int64_t job, const uint8_t hash[32], int with_checkpoint,
                         struct store_job *out)
{
    memset(out, 0, sizeof *out);
    int rc = store__get("job runner get",
                        "SELECT " JOB_COLS ", j.checkpoint FROM jobs j WHERE j.id = ? AND"
                        " j.runner_hash = ? AND j.state = 'running'",
                        "ib", job, hash, (size_t)32, JOB_FMT "B", JOB_OUT(out),
                        CHECKPOINT_OUT(out, with_checkpoint));
    if (rc != STORE_OK)
        store_job_release(out);
    return rc;
}
