/*
 * The SQLite store of linkaged: opening the database, the migration runner, the WAL
 * checkpoint thread, and the queries of each area (accounts, teams and projects,
 * designs). Nothing here knows HTTP; functions take and fill plain structs.
 *
 * Connections: every thread that calls into the store gets a connection of its own,
 * opened on first use (WAL, foreign keys on, busy timeout, synchronous=FULL,
 * wal_autocheckpoint=0) and closed when the thread exits. A separate checkpoint thread
 * runs passive WAL checkpoints, so request threads never stall behind one.
 *
 * Errors: functions return STORE_OK, a positive outcome code (STORE_NOTFOUND,
 * STORE_CONFLICT...) or STORE_ERROR for a database failure, which has been logged with
 * its SQLite message through the common logger (lk/log.h, component "store"; never
 * returned to clients).
 *
 * Thread-safety: every function is safe from any thread after store_open().
 */
#ifndef LK_STORE_H
#define LK_STORE_H

#include <stddef.h>
#include <stdint.h>

enum store_status {
    STORE_OK = 0,
    STORE_NOTFOUND = 1, /* no such row, or the caller may not see it */
    STORE_CONFLICT = 2, /* unique key, stale version, last owner... (see each function) */
    STORE_FORBIDDEN = 3,
    STORE_ERROR = -1,
};

/* ------------------------------------------------------------------------------------ */
/* Database                                                                             */
/* ------------------------------------------------------------------------------------ */

/*
 * Open (creating it and its parent directories) the database at `path`, apply the
 * pending migrations found in `migrations_dir` in one transaction, and start the
 * checkpoint thread. Returns 0 or -1 with a message in `err`.
 */
int store_open(const char *path, const char *migrations_dir, char *err, size_t errn);

/* Stop the checkpoint thread, run a final TRUNCATE checkpoint and close. */
void store_close(void);

/* Whether the calling thread's last STORE_ERROR came from storage that refuses writes
 * (disk full, read-only, I/O error); reading it clears it. */
int store_unwritable(void);

/* The highest applied migration version, or -1. */
int store_schema_version(void);

/*
 * Apply migrations to the calling thread's connection: the files NNNN_name.sql (or
 * NNNN-name.sql) of `dir`, in order of NNNN, those not yet recorded in
 * schema_migrations, in one transaction. A database that records a version the
 * directory lacks is refused (it is newer than this build). Returns 0 or -1 with `err`
 * set.
 */
int store_migrate(const char *dir, char *err, size_t errn);

/* Job statistics for /metrics: queued and running counts (0 when unknown). */
void store_job_counts(int64_t *queued, int64_t *running);

/* SHA-256 of `len` bytes (secret.c, with nettle). */
void store_sha256(const void *data, size_t len, uint8_t out[32]);

/*
 * A new secret: `prefix` and the base64url of 256 random bits (43 characters) into
 * `out` (`n` bytes, at least strlen(prefix) + 44), and its SHA-256, which is what the
 * store keeps, into `hash`. 0, or -1 when no random bytes came or it does not fit.
 */
int store_secret(const char *prefix, char *out, size_t n, uint8_t hash[32]);

/* `n` bytes (at most 256) from the kernel's random source (getentropy). 0 or -1. */
int store_random(void *buf, size_t n);

/* ------------------------------------------------------------------------------------ */
/* Accounts (store_accounts.c)                                                          */
/* ------------------------------------------------------------------------------------ */

#define STORE_EMAIL_MAX 254
#define STORE_NAME_MAX  200
#define STORE_PHC_MAX   160

struct store_user {
    int64_t id;
    char email[STORE_EMAIL_MAX + 1];
    char name[STORE_NAME_MAX + 1];
    int64_t created_at;
};

/* Create a user. STORE_CONFLICT when the email is taken. */
int store_user_create(const char *email, const char *name, const char *phc,
                      struct store_user *out);
/* Look a user up by email (case-insensitive), with the PHC string when `phc` != NULL. */
int store_user_by_email(const char *email, struct store_user *out, char *phc,
                        size_t phcn);
int store_user_get(int64_t id, struct store_user *out);

enum store_token_kind { STORE_TOKEN_SESSION = 1, STORE_TOKEN_API = 2 };

struct store_token {
    int64_t id;
    int64_t user_id;
    enum store_token_kind kind;
    char name[STORE_NAME_MAX + 1];
    int64_t created_at, last_used_at, expires_at, idle_seconds;
};

/* Record a token by its SHA-256 `hash`. Fills `out`. */
int store_token_create(int64_t user, enum store_token_kind kind, const char *name,
                       const uint8_t hash[32], int64_t now, int64_t expires_at,
                       int64_t idle_seconds, struct store_token *out);

/*
 * The live token with `hash` at time `now` (not revoked, before its absolute and idle
 * expiry). Refreshes last_used_at when it is older than `touch_s` seconds.
 */
int store_token_lookup(const uint8_t hash[32], int64_t now, int64_t touch_s,
                       struct store_token *out);

/* Revoke token `id` of `user` (only a `kind` one when kind != 0). STORE_NOTFOUND. */
int store_token_revoke(int64_t user, int64_t id, int kind, int64_t now);

/* Call `fn` for each live API token of `user`, newest first. */
int store_token_list(int64_t user, int64_t now,
                     int (*fn)(void *ctx, const struct store_token *t), void *ctx);

/* ------------------------------------------------------------------------------------ */
/* Teams and projects (store_teams.c)                                                   */
/* ------------------------------------------------------------------------------------ */

enum store_role {
    STORE_ROLE_NONE = 0,
    STORE_VIEWER = 1,
    STORE_EDITOR = 2,
    STORE_OWNER = 3
};

const char *store_role_name(enum store_role r);
/* Role from its name, or STORE_ROLE_NONE. */
enum store_role store_role_parse(const char *s);

struct store_team {
    int64_t id;
    char name[STORE_NAME_MAX + 1];
    int64_t created_at;
    enum store_role role; /* the caller's */
};

struct store_member {
    int64_t user_id;
    char email[STORE_EMAIL_MAX + 1];
    char name[STORE_NAME_MAX + 1];
    enum store_role role;
    int64_t added_at;
};

struct store_project {
    int64_t id, team_id;
    char name[STORE_NAME_MAX + 1];
    int64_t created_at, created_by, updated_at;
    enum store_role role; /* the caller's role in the team */
};

/* Create a team with `user` as its owner. */
int store_team_create(int64_t user, const char *name, struct store_team *out);
/* Team `team` as seen by `user`: STORE_NOTFOUND unless a member. */
int store_team_get(int64_t team, int64_t user, struct store_team *out);
int store_team_list(int64_t user, int (*fn)(void *ctx, const struct store_team *t),
                    void *ctx);

int store_member_list(int64_t team, int (*fn)(void *ctx, const struct store_member *m),
                      void *ctx);
/* STORE_NOTFOUND: no user with `email`; STORE_CONFLICT: already a member. */
int store_member_add(int64_t team, const char *email, enum store_role role,
                     struct store_member *out);
/*
 * Change a member's role (`role` != NONE) or remove the member (`role` == NONE).
 * STORE_NOTFOUND: not a member; STORE_CONFLICT: it would leave the team without an owner.
 */
int store_member_set(int64_t team, int64_t user, enum store_role role,
                     struct store_member *out);

int store_project_create(int64_t team, int64_t user, const char *name,
                         struct store_project *out);
/* Project `project` as seen by `user` (with the user's role): STORE_NOTFOUND unless a
 * member of its team. */
int store_project_get(int64_t project, int64_t user, struct store_project *out);
int store_project_list(int64_t team, int (*fn)(void *ctx, const struct store_project *p),
                       void *ctx);
int store_project_rename(int64_t project, const char *name, struct store_project *out);
int store_project_delete(int64_t project);

/* ------------------------------------------------------------------------------------ */
/* Designs (store_designs.c)                                                            */
/* ------------------------------------------------------------------------------------ */

struct store_design {
    int64_t id, project_id, team_id;
    char name[STORE_NAME_MAX + 1];
    int64_t version;
    int64_t root_step, current_step;
    int64_t created_at, created_by, updated_at;
    enum store_role role; /* the caller's */
};

/* A step; the strings are owned (free with store_step_release()). */
struct store_step {
    int64_t id, design_id, parent_id; /* parent 0: the root */
    char kind[16];
    char *assembly;         /* linkage-assembly JSON text; NULL when not asked for */
    char *motors_remaining; /* JSON array text */
    char *summary;          /* JSON object text */
    int64_t created_at, created_by;
};

void store_step_release(struct store_step *s);

/*
 * Create design `name` in `project` with its root step (kind "input") holding
 * `assembly` (JSON text) and `motors` (JSON array text).
 */
int store_design_create(int64_t project, int64_t user, const char *name,
                        const char *assembly, const char *motors, const char *summary,
                        struct store_design *out);

/* Design `design` as seen by `user`: STORE_NOTFOUND unless a member of its team. */
int store_design_get(int64_t design, int64_t user, struct store_design *out);

int store_design_list(int64_t project, int (*fn)(void *ctx, const struct store_design *d),
                      void *ctx);

/* Step `step` of `design` (with its assembly when `with_assembly`). STORE_NOTFOUND. */
int store_step_get(int64_t design, int64_t step, int with_assembly,
                   struct store_step *out);

/* Call `fn` for every step of `design` in creation order (no assemblies). */
int store_step_list(int64_t design, int (*fn)(void *ctx, const struct store_step *s),
                    void *ctx);

/*
 * Move the design's current step to `step` if its version is still `version`.
 * STORE_NOTFOUND: no such step in the design; STORE_CONFLICT: stale version. `out`
 * receives the design's state after the call (the current one on conflict).
 */
int store_design_checkout(int64_t design, int64_t version, int64_t step, int64_t user,
                          struct store_design *out);

/*
 * Add a step made from the current step `parent` if the design's version is still
 * `version`, and make it current. STORE_CONFLICT: stale version (out: current state).
 * For the candidate, auxiliary and optimize steps the lead wires next.
 */
int store_step_add(int64_t design, int64_t version, int64_t parent, const char *kind,
                   const char *assembly, const char *motors, const char *summary,
                   int64_t user, struct store_design *out, int64_t *step_out);

/*
 * Record the candidate search made on `step` of `design` (`candidates`: JSON array text),
 * replacing an earlier one on the same step.
 */
int store_search_put(int64_t design, int64_t step, const char *motor,
                     const char *candidates, int64_t user);

/* The last search on `step`: its candidates' JSON text (caller frees). STORE_NOTFOUND. */
int store_search_get(int64_t design, int64_t step, char **candidates);

/* ------------------------------------------------------------------------------------ */
/* Jobs (store_jobs.c)                                                                  */
/* ------------------------------------------------------------------------------------ */

/* A job row; the strings and the checkpoint are owned (store_job_release()). */
struct store_job {
    int64_t id, team_id, user_id, design_id, step_id;
    char state[16];
    int64_t priority, not_before, evals, seed;
    char *params, *progress, *error; /* JSON text, JSON text, NULL or text */
    int64_t lease_token, result_step;
    int cancel_requested, pause_requested;
    int64_t created_at, updated_at, started_at, finished_at;
    void *checkpoint; /* only when asked for */
    size_t checkpoint_len;
    int role; /* the caller's role in the job's team (store_job_get with a user) */
    /* The Slurm executor's run (0 / "" when the job never went to Slurm). */
    int64_t slurm_job, slurm_failures, lease_expires;
    char slurm_state[24];
};

void store_job_release(struct store_job *j);

/* Queue a job (state 'queued'). */
int store_job_create(int64_t team, int64_t user, int64_t design, int64_t step,
                     int64_t priority, int64_t not_before, int64_t evals, int64_t seed,
                     const char *params, struct store_job *out);

/* Job `job` as seen by `user` (0: no access check). STORE_NOTFOUND unless a member of
 * the job's team. The checkpoint blob only when `with_checkpoint`. */
int store_job_get(int64_t job, int64_t user, int with_checkpoint, struct store_job *out);

/* Jobs of `user`'s teams, newest first (of `design` only when it is not 0). */
int store_job_list(int64_t user, int64_t design,
                   int (*fn)(void *ctx, const struct store_job *j), void *ctx);

enum store_job_request { STORE_JOB_CANCEL, STORE_JOB_PAUSE, STORE_JOB_RESUME };

/* Cancel, pause or resume: immediate for a job that is not running, a request that its
 * worker honours after the current generation otherwise. STORE_CONFLICT: finished. */
int store_job_request(int64_t job, enum store_job_request what);

/*
 * The runner: pick the next runnable job (queued, or running with an expired lease;
 * not_before reached; fair across teams) and take its lease in one transaction.
 * `*token` is the new fencing token. STORE_NOTFOUND when nothing is runnable.
 */
int store_job_pick(int64_t now, const char *owner, int64_t lease_s, int64_t *job,
                   int64_t *token);

/* Record a generation's progress and checkpoint (`blob` NULL keeps the previous one) and
 * extend the lease, fenced by `token` (and reset the count of dead batch runs); reports
 * the cancel and pause requests. STORE_CONFLICT: the lease is lost. */
int store_job_progress(int64_t job, int64_t token, const char *progress, const void *blob,
                       size_t n, int64_t now, int64_t lease_s, int *cancel, int *pause);

/*
 * End a run, fenced by `token`: set `state` ('done', 'failed', 'cancelled', 'paused', or
 * 'queued' to give the job back), and with `assembly` add the result as an 'optimize'
 * step under the job's step in the same transaction (it becomes current if the design
 * still stands on the job's step). The run's job-run token, if any, is revoked.
 * STORE_CONFLICT: the lease is lost.
 */
int store_job_finish(int64_t job, int64_t token, const char *state, const char *progress,
                     const char *error, const char *assembly, const char *motors,
                     const char *summary, int64_t *result_step);

/* Give back every lease `owner` holds: state 'queued', except jobs with a Slurm batch run,
 * which stay 'running' with an expired lease and no owner, so that the next daemon adopts
 * the run (store_job_adopt) instead of starting it again. */
int store_job_release_leases(const char *owner);

/*
 * Expire now the leases of running jobs whose owner has died: `gone(ctx, job, owner)` is
 * asked for each running job's lease owner and says whether it is gone (a process of
 * this host that no longer exists), so that its job resumes without waiting out the
 * lease.
 */
int store_job_reclaim(int (*gone)(void *ctx, int64_t job, const char *owner), void *ctx);

/* ------------------------------------------------------------------------------------ */
/* The Slurm executor's side (server/jobs/slurm.c, and the job-run routes)              */
/* ------------------------------------------------------------------------------------ */

/* Give the run of lease `token` the job-run token whose SHA-256 is `hash` (replacing and
 * so revoking any earlier one) and forget the Slurm id of an earlier batch run.
 * STORE_CONFLICT: the lease is lost. */
int store_job_runner_set(int64_t job, int64_t token, const uint8_t hash[32]);

/* Record the Slurm job id (and `state`, may be NULL) of the batch run of lease `token`.
 * STORE_CONFLICT: the lease is lost. */
int store_job_slurm_set(int64_t job, int64_t token, int64_t slurm_job, const char *state);

/* Record what squeue says of the batch run (`state`, NULL: unchanged) and extend the
 * lease to `now` + `lease_s`. STORE_CONFLICT: the lease is lost. */
int store_job_slurm_touch(int64_t job, int64_t token, const char *state, int64_t now,
                          int64_t lease_s);

/*
 * Call `fn` for each running job with a Slurm batch run (slurm_job set) leased by
 * `owner`; with `owner` NULL, for those whose lease expired before `now` or has no owner
 * (left by a daemon that stopped or died). No checkpoints.
 */
int store_job_slurm_list(const char *owner, int64_t now,
                         int (*fn)(void *ctx, const struct store_job *j), void *ctx);

/* Take over the expired or ownerless lease `token` of a job whose batch run still lives,
 * keeping the token (the run goes on). STORE_CONFLICT: someone took it meanwhile. */
int store_job_adopt(int64_t job, int64_t token, const char *owner, int64_t now,
                    int64_t lease_s);

/* The batch run of lease `token` died without a result: count the failure (reset by the
 * next progress write), revoke its job-run token and fence it out with a new lease
 * token, `*new_token`. STORE_CONFLICT: the lease is lost. */
int store_job_relaunch(int64_t job, int64_t token, int64_t now, int64_t lease_s,
                       int64_t *new_token);

/* Job `job` if it is running and its job-run token has the SHA-256 `hash` (with the
 * checkpoint when `with_checkpoint`). STORE_NOTFOUND otherwise. */
int store_job_runner_get(int64_t job, const uint8_t hash[32], int with_checkpoint,
                         struct store_job *out);

#endif
