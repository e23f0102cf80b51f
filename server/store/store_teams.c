/*
 * Teams, members and projects in the store. Every lookup that a client triggers joins
 * the caller's membership, so an object outside the caller's teams is simply not found.
 */
#include <sqlite3.h>
#include <stdio.h>
#include <string.h>

#include "store/internal.h"

const char *store_role_name(enum store_role r)
{
    switch (r) {
    case STORE_OWNER:
        return "owner";
    case STORE_EDITOR:
        return "editor";
    case STORE_VIEWER:
        return "viewer";
    default:
        return "none";
    }
}

enum store_role store_role_parse(const char *s)
{
    if (!s)
        return STORE_ROLE_NONE;
    if (strcmp(s, "owner") == 0)
        return STORE_OWNER;
    if (strcmp(s, "editor") == 0)
        return STORE_EDITOR;
    if (strcmp(s, "viewer") == 0)
        return STORE_VIEWER;
    return STORE_ROLE_NONE;
}

static enum store_role column_role(sqlite3_stmt *st, int col)
{
    return store_role_parse((const char *)sqlite3_column_text(st, col));
}

/* ------------------------------------------------------------------------------------ */
/* Teams                                                                                */
/* ------------------------------------------------------------------------------------ */

static void read_team(sqlite3_stmt *st, struct store_team *t)
{
    t->id = sqlite3_column_int64(st, 0);
    store__copy_column(st, 1, t->name, sizeof t->name);
    t->created_at = sqlite3_column_int64(st, 2);
    t->role = column_role(st, 3);
}

int store_team_create(int64_t user, const char *name, struct store_team *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db || store__begin(db) != STORE_OK)
        return STORE_ERROR;
    int64_t now = store__now();
    int rc = store__prepare(
        db, "INSERT INTO teams (name, created_at, created_by) VALUES (?, ?, ?)", &st);
    if (rc != STORE_OK)
        goto out;
    sqlite3_bind_text(st, 1, name, -1, SQLITE_STATIC);
    sqlite3_bind_int64(st, 2, now);
    sqlite3_bind_int64(st, 3, user);
    int s = sqlite3_step(st);
    if (s != SQLITE_DONE) {
        rc = store__fail(db, s, "team create");
        goto out;
    }
    sqlite3_finalize(st);
    st = NULL;
    out->id = sqlite3_last_insert_rowid(db);
    snprintf(out->name, sizeof out->name, "%s", name);
    out->created_at = now;
    out->role = STORE_OWNER;
    rc = store__prepare(db,
                        "INSERT INTO members (team_id, user_id, role, added_at)"
                        " VALUES (?, ?, 'owner', ?)",
                        &st);
    if (rc != STORE_OK)
        goto out;
    sqlite3_bind_int64(st, 1, out->id);
    sqlite3_bind_int64(st, 2, user);
    sqlite3_bind_int64(st, 3, now);
    s = sqlite3_step(st);
    if (s != SQLITE_DONE) {
        rc = store__fail(db, s, "team owner");
        goto out;
    }
    sqlite3_finalize(st);
    st = NULL;
    rc = store__commit(db);
out:
    sqlite3_finalize(st);
    if (rc != STORE_OK)
        store__rollback(db);
    return rc;
}

int store_team_get(int64_t team, int64_t user, struct store_team *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "SELECT t.id, t.name, t.created_at, m.role FROM teams t"
                            " JOIN members m ON m.team_id = t.id AND m.user_id = ?"
                            " WHERE t.id = ?",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, user);
    sqlite3_bind_int64(st, 2, team);
    rc = store__step_one(db, st, "team get");
    if (rc == STORE_OK)
        read_team(st, out);
    sqlite3_finalize(st);
    return rc;
}

int store_team_list(int64_t user, int (*fn)(void *ctx, const struct store_team *t),
                    void *ctx)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "SELECT t.id, t.name, t.created_at, m.role FROM teams t"
                            " JOIN members m ON m.team_id = t.id WHERE m.user_id = ?"
                            " ORDER BY t.id",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, user);
    int s;
    while ((s = sqlite3_step(st)) == SQLITE_ROW) {
        struct store_team t;
        read_team(st, &t);
        if (fn(ctx, &t) != 0)
            break;
    }
    rc = s == SQLITE_DONE || s == SQLITE_ROW ? STORE_OK : store__fail(db, s, "team list");
    sqlite3_finalize(st);
    return rc;
}

/* ------------------------------------------------------------------------------------ */
/* Members                                                                              */
/* ------------------------------------------------------------------------------------ */

#define MEMBER_SELECT                                                                    \
    "SELECT m.user_id, u.email, u.name, m.role, m.added_at FROM members m"               \
    " JOIN users u ON u.id = m.user_id"

static void read_member(sqlite3_stmt *st, struct store_member *m)
{
    m->user_id = sqlite3_column_int64(st, 0);
    store__copy_column(st, 1, m->email, sizeof m->email);
    store__copy_column(st, 2, m->name, sizeof m->name);
    m->role = column_role(st, 3);
    m->added_at = sqlite3_column_int64(st, 4);
}

int store_member_list(int64_t team, int (*fn)(void *ctx, const struct store_member *m),
                      void *ctx)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(
        db, MEMBER_SELECT " WHERE m.team_id = ? ORDER BY m.added_at, m.user_id", &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, team);
    int s;
    while ((s = sqlite3_step(st)) == SQLITE_ROW) {
        struct store_member m;
        read_member(st, &m);
        if (fn(ctx, &m) != 0)
            break;
    }
    rc = s == SQLITE_DONE || s == SQLITE_ROW ? STORE_OK
                                             : store__fail(db, s, "member list");
    sqlite3_finalize(st);
    return rc;
}

static int member_get(sqlite3 *db, int64_t team, int64_t user, struct store_member *out)
{
    sqlite3_stmt *st = NULL;
    int rc =
        store__prepare(db, MEMBER_SELECT " WHERE m.team_id = ? AND m.user_id = ?", &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, team);
    sqlite3_bind_int64(st, 2, user);
    rc = store__step_one(db, st, "member get");
    if (rc == STORE_OK)
        read_member(st, out);
    sqlite3_finalize(st);
    return rc;
}

int store_member_add(int64_t team, const char *email, enum store_role role,
                     struct store_member *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db || store__begin(db) != STORE_OK)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "INSERT INTO members (team_id, user_id, role, added_at)"
                            " SELECT ?, id, ?, ? FROM users WHERE email = ?",
                            &st);
    if (rc != STORE_OK)
        goto out;
    sqlite3_bind_int64(st, 1, team);
    sqlite3_bind_text(st, 2, store_role_name(role), -1, SQLITE_STATIC);
    sqlite3_bind_int64(st, 3, store__now());
    sqlite3_bind_text(st, 4, email, -1, SQLITE_STATIC);
    int s = sqlite3_step(st);
    if (s == SQLITE_CONSTRAINT_PRIMARYKEY) {
        rc = STORE_CONFLICT;
        goto out;
    }
    if (s != SQLITE_DONE) {
        rc = store__fail(db, s, "member add");
        goto out;
    }
    if (sqlite3_changes(db) == 0) {
        rc = STORE_NOTFOUND;
        goto out;
    }
    sqlite3_finalize(st);
    st = NULL;
    struct store_user u;
    rc = store_user_by_email(email, &u, NULL, 0);
    if (rc == STORE_OK)
        rc = member_get(db, team, u.id, out);
    if (rc == STORE_OK)
        rc = store__commit(db);
out:
    sqlite3_finalize(st);
    if (rc != STORE_OK)
        store__rollback(db);
    return rc;
}

int store_member_set(int64_t team, int64_t user, enum store_role role,
                     struct store_member *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db || store__begin(db) != STORE_OK)
        return STORE_ERROR;
    int rc = member_get(db, team, user, out);
    if (rc != STORE_OK)
        goto out;
    if (out->role == STORE_OWNER && role != STORE_OWNER) {
        /* Keep at least one owner. */
        rc = store__prepare(
            db, "SELECT count(*) FROM members WHERE team_id = ? AND role = 'owner'", &st);
        if (rc != STORE_OK)
            goto out;
        sqlite3_bind_int64(st, 1, team);
        int s = sqlite3_step(st);
        if (s != SQLITE_ROW) {
            rc = store__fail(db, s, "owner count");
            goto out;
        }
        int owners = sqlite3_column_int(st, 0);
        sqlite3_finalize(st);
        st = NULL;
        if (owners <= 1) {
            rc = STORE_CONFLICT;
            goto out;
        }
    }
    if (role == STORE_ROLE_NONE)
        rc = store__prepare(db, "DELETE FROM members WHERE team_id = ?1 AND user_id = ?2",
                            &st);
    else
        rc = store__prepare(
            db, "UPDATE members SET role = ?3 WHERE team_id = ?1 AND user_id = ?2", &st);
    if (rc != STORE_OK)
        goto out;
    sqlite3_bind_int64(st, 1, team);
    sqlite3_bind_int64(st, 2, user);
    if (role != STORE_ROLE_NONE)
        sqlite3_bind_text(st, 3, store_role_name(role), -1, SQLITE_STATIC);
    int s = sqlite3_step(st);
    if (s != SQLITE_DONE) {
        rc = store__fail(db, s, "member set");
        goto out;
    }
    sqlite3_finalize(st);
    st = NULL;
    out->role = role;
    rc = store__commit(db);
out:
    sqlite3_finalize(st);
    if (rc != STORE_OK)
        store__rollback(db);
    return rc;
}

/* ------------------------------------------------------------------------------------ */
/* Projects                                                                             */
/* ------------------------------------------------------------------------------------ */

#define PROJECT_COLUMNS                                                                  \
    "p.id, p.team_id, p.name, p.created_at, p.created_by, p.updated_at"
#define PROJECT_RETURNING "id, team_id, name, created_at, created_by, updated_at"

static void read_project(sqlite3_stmt *st, struct store_project *p, int with_role)
{
    p->id = sqlite3_column_int64(st, 0);
    p->team_id = sqlite3_column_int64(st, 1);
    store__copy_column(st, 2, p->name, sizeof p->name);
    p->created_at = sqlite3_column_int64(st, 3);
    p->created_by = sqlite3_column_int64(st, 4);
    p->updated_at = sqlite3_column_int64(st, 5);
    p->role = with_role ? column_role(st, 6) : STORE_ROLE_NONE;
}

int store_project_create(int64_t team, int64_t user, const char *name,
                         struct store_project *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(
        db,
        "INSERT INTO projects (team_id, name, created_at, created_by,"
        " updated_at) VALUES (?1, ?2, ?3, ?4, ?3) RETURNING " PROJECT_RETURNING,
        &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, team);
    sqlite3_bind_text(st, 2, name, -1, SQLITE_STATIC);
    sqlite3_bind_int64(st, 3, store__now());
    sqlite3_bind_int64(st, 4, user);
    int s = sqlite3_step(st);
    if (s == SQLITE_ROW) {
        read_project(st, out, 0);
        rc = STORE_OK;
    } else {
        rc = store__fail(db, s, "project create");
    }
    sqlite3_finalize(st);
    return rc;
}

int store_project_get(int64_t project, int64_t user, struct store_project *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "SELECT " PROJECT_COLUMNS ", m.role FROM projects p"
                            " JOIN members m ON m.team_id = p.team_id AND m.user_id = ?"
                            " WHERE p.id = ?",
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, user);
    sqlite3_bind_int64(st, 2, project);
    rc = store__step_one(db, st, "project get");
    if (rc == STORE_OK)
        read_project(st, out, 1);
    sqlite3_finalize(st);
    return rc;
}

int store_project_list(int64_t team, int (*fn)(void *ctx, const struct store_project *p),
                       void *ctx)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc =
        store__prepare(db,
                       "SELECT " PROJECT_COLUMNS " FROM projects p WHERE p.team_id = ?"
                       " ORDER BY p.id",
                       &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, team);
    int s;
    while ((s = sqlite3_step(st)) == SQLITE_ROW) {
        struct store_project p;
        read_project(st, &p, 0);
        if (fn(ctx, &p) != 0)
            break;
    }
    rc = s == SQLITE_DONE || s == SQLITE_ROW ? STORE_OK
                                             : store__fail(db, s, "project list");
    sqlite3_finalize(st);
    return rc;
}

int store_project_rename(int64_t project, const char *name, struct store_project *out)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db,
                            "UPDATE projects SET name = ?, updated_at = ? WHERE id = ?"
                            " RETURNING " PROJECT_RETURNING,
                            &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_text(st, 1, name, -1, SQLITE_STATIC);
    sqlite3_bind_int64(st, 2, store__now());
    sqlite3_bind_int64(st, 3, project);
    int s = sqlite3_step(st);
    enum store_role role = out->role;
    if (s == SQLITE_ROW) {
        read_project(st, out, 0);
        out->role = role;
        rc = STORE_OK;
    } else {
        rc = s == SQLITE_DONE ? STORE_NOTFOUND : store__fail(db, s, "project rename");
    }
    sqlite3_finalize(st);
    return rc;
}

int store_project_delete(int64_t project)
{
    sqlite3 *db = store_db();
    sqlite3_stmt *st = NULL;
    if (!db)
        return STORE_ERROR;
    int rc = store__prepare(db, "DELETE FROM projects WHERE id = ?", &st);
    if (rc != STORE_OK)
        return rc;
    sqlite3_bind_int64(st, 1, project);
    int s = sqlite3_step(st);
    if (s == SQLITE_DONE)
        rc = sqlite3_changes(db) > 0 ? STORE_OK : STORE_NOTFOUND;
    else
        rc = store__fail(db, s, "project delete");
    sqlite3_finalize(st);
    return rc;
}
