/*
 * Declarations shared by the store's source files; not for other layers.
 *
 * Statements (stmt.c). Every query of the store runs through store__get(),
 * store__exec() or the store__query() / store__next() / store__end() loop, on the
 * calling thread's connection (store_db()). Parameters ?1, ?2... are bound in order
 * from a format string, one letter each:
 *   'i'  int64_t
 *   'I'  int64_t, bound as NULL when it is 0
 *   't'  const char *, NULL binds NULL (not copied: it outlives the statement)
 *   'b'  const void *, size_t: a blob, NULL binds NULL (not copied)
 * Columns are read in order into destinations from another format string:
 *   'i'  int64_t *            (NULL reads 0)
 *   'd'  int *
 *   's'  char *, size_t       copied and truncated, NULL reads ""
 *   'S'  char **              strdup'ed, NULL reads ""; caller frees
 *   'z'  char **              strdup'ed, NULL stays NULL; caller frees
 *   'B'  void **, size_t *    a blob copied (caller frees) when the column is a blob,
 *                             else untouched; skipped when the void ** is NULL
 *   'r'  enum store_role *
 *   'k'  enum store_token_kind *
 * Outcomes are the store's codes: a UNIQUE or PRIMARY KEY violation is STORE_CONFLICT;
 * any other failure is STORE_ERROR, logged with `what` and SQLite's message by
 * store__fail() (which also records whether the storage refuses writes), except a
 * missing connection and running out of memory while copying a column, which return
 * STORE_ERROR quietly as before. On an error nothing is left for the caller to free.
 *
 * Thread-safety: safe from any thread; each works on the calling thread's connection,
 * and a struct store_stmt belongs to the thread that made it.
 */
#ifndef LK_STORE_INTERNAL_H
#define LK_STORE_INTERNAL_H

#include <sqlite3.h>
#include <stdint.h>

#include "lk/log.h"
#include "store/store.h"

/* SQL joining `m`, the calling user's membership (the next parameter is the user) of
 * the team whose id is the column `team`: rows of other teams are not found. */
#define STORE_MEMBER_OF(team) " JOIN members m ON m.team_id = " team " AND m.user_id = ?"

/* The calling thread's connection (opened on first use), or NULL on failure. */
sqlite3 *store_db(void);

/* Log SQLite's message for `rc` on `db` with `what`; returns STORE_ERROR. */
int store__fail(sqlite3 *db, int rc, const char *what);

/* Connections (db.c), for the lifetime in open.c: remember the database path and make
 * the per-thread key (0, or -1 with `err`); a new connection with the store's pragmas
 * (NULL on failure) and its closing; this thread's connection if it has one; whether the
 * store is open; close this thread's connection and forget the key. */
int store__conn_init(const char *path, char *err, size_t errn);
sqlite3 *store__open_conn(int autocheckpoint);
void store__close_conn(void *db);
sqlite3 *store__thread_conn(void);
int store__is_open(void);
void store__conn_fini(void);

/* A statement being stepped through its rows. */
struct store_stmt {
    sqlite3 *db;
    sqlite3_stmt *st;
    const char *what;
    int rc; /* STORE_OK while rows may follow, else the outcome */
    /* What the last read allocated ('S', 'z', 'B'), freed if the statement then fails. */
    char **strs[4];
    int n_strs;
    void **blob;
};

/* Prepare `sql` and bind its parameters from `binds` (the values follow). STORE_OK, or
 * the error, also left in q->rc (store__end() is still called). */
int store__query(struct store_stmt *q, const char *what, const char *sql,
                 const char *binds, ...);

/* Step to the next row and read it into the destinations of `cols`. 1 with a row read;
 * 0 after the last row (q->rc stays STORE_OK) or on an error (q->rc says which). */
int store__next(struct store_stmt *q, const char *cols, ...);

/* Finalize `q` and return q->rc: STORE_OK when the rows ran out or the caller stopped. */
int store__end(struct store_stmt *q);

/*
 * One statement, run to its end: the values for `binds`, then a format string of
 * columns and their destinations. The first row is read: STORE_OK, or STORE_NOTFOUND
 * when there is none (the destinations untouched).
 */
int store__get(const char *what, const char *sql, const char *binds, ...);

/* A statement without rows. STORE_OK when it changed a row, `if_none` when it changed
 * none (STORE_OK, STORE_NOTFOUND, STORE_CONFLICT... as the caller means it). */
int store__exec(int if_none, const char *what, const char *sql, const char *binds, ...);

/* The rowid of the connection's last INSERT. */
int64_t store__last_id(void);

/* BEGIN IMMEDIATE: STORE_OK or STORE_ERROR. */
int store__begin(void);

/* End the transaction with the outcome `rc` of its work: COMMIT when it is STORE_OK
 * (STORE_ERROR, rolled back, when the commit fails), ROLLBACK otherwise. Returns the
 * outcome. */
int store__commit(int rc);

/* ROLLBACK if a transaction is open, even with no memory left. */
void store__rollback(sqlite3 *db);

int64_t store__now(void);

/* Insert a step of `design` under `parent` (0: the root) in the caller's transaction
 * (store_designs.c); its id into `*id`. */
int store__step_insert(int64_t design, int64_t parent, const char *kind,
                       const char *assembly, const char *motors, const char *summary,
                       int64_t user, int64_t now, int64_t *id);

#endif
