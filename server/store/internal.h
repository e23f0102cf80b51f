/*
 * Declarations shared by the store's source files; not for other layers.
 */
#ifndef LK_STORE_INTERNAL_H
#define LK_STORE_INTERNAL_H

#include <sqlite3.h>
#include <stdint.h>

#include "lk/log.h"
#include "store/store.h"

/* Log SQLite's message for `rc` on `db` with `what`; returns STORE_ERROR. */
int store__fail(sqlite3 *db, int rc, const char *what);

/* Step `st` for one row: STORE_OK with the row ready to read, STORE_NOTFOUND when there
 * is none, or STORE_ERROR logged as `what`. The caller finalizes `st`. */
int store__step_one(sqlite3 *db, sqlite3_stmt *st, const char *what);

/* sqlite3_prepare_v2, logging failures. STORE_OK or STORE_ERROR. */
int store__prepare(sqlite3 *db, const char *sql, sqlite3_stmt **st);

/* BEGIN IMMEDIATE / COMMIT (rolls back on failure) / ROLLBACK if a transaction is open.
 */
int store__begin(sqlite3 *db);
int store__commit(sqlite3 *db);
void store__rollback(sqlite3 *db);

/* Column text copied into `dst` (size `n`, truncated) or strdup'ed (caller frees). */
void store__copy_column(sqlite3_stmt *st, int col, char *dst, size_t n);
char *store__dup_column(sqlite3_stmt *st, int col);

int64_t store__now(void);

#endif
