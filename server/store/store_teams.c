/*
 * Teams, members and projects in the store. Every lookup that a client triggers joins
 * the caller's membership, so an object outside the caller's teams is simply not found.
 */
#include <stdio.h>
#include <string.h>

#include "store/internal.h"

/* ------------------------------------------------------------------------------------ */
/* Teams                                                                                */
/* ------------------------------------------------------------------------------------ */

/* A team's columns (with the caller's role), format (internal.h) and destinations. */
#define TEAM_SELECT                                                                      \
    "SELECT t.id, t.name, t.created_at, m.role FROM teams t"                             \
    " JOIN members m ON m.team_id = t.id"
#define TEAM_FMT    "isir"
#define TEAM_OUT(t) &(t)->id, (t)->name, sizeof(t)->name, &(t)->created_at, &(t)->role

int store_team_create(int64_t user, const char *name, struct store_team *out)
{
    int64_t now = store__now();
    int rc = store__begin();
    if (rc != STORE_OK)
        return rc;
    rc = store__exec(STORE_OK, "team create",
                     "INSERT INTO teams (name, created_at, created_by) VALUES (?, ?, ?)",
                     "tii", name, now, user);
    if (rc == STORE_OK) {
        out->id = store__last_id();
        snprintf(out->name, sizeof out->name, "%s", name);
        out->created_at = now;
        out->role = STORE_OWNER;
        rc = store__exec(STORE_OK, "team owner",
                         "INSERT INTO members (team_id, user_id, role, added_at)"
                         " VALUES (?, ?, 'owner', ?)",
                         "iii", out->id, user, now);
    }
    return store__commit(rc);
}

int store_team_get(int64_t team, int64_t user, struct store_team *out)
{
    return store__get("team get", TEAM_SELECT " AND m.user_id = ? WHERE t.id = ?", "ii",
                      user, team, TEAM_FMT, TEAM_OUT(out));
}

int store_team_list(int64_t user, int (*fn)(void *ctx, const struct store_team *t),
                    void *ctx)
{
    struct store_stmt q;
    struct store_team t;
    store__query(&q, "team list", TEAM_SELECT " WHERE m.user_id = ? ORDER BY t.id", "i",
                 user);
    while (store__next(&q, TEAM_FMT, TEAM_OUT(&t)) && fn(ctx, &t) == 0)
        ;
    return store__end(&q);
}

/* ------------------------------------------------------------------------------------ */
/* Members                                                                              */
/* ------------------------------------------------------------------------------------ */

#define MEMBER_SELECT                                                                    \
    "SELECT m.user_id, u.email, u.name, m.role, m.added_at FROM members m"               \
    " JOIN users u ON u.id = m.user_id"
#define MEMBER_FMT "issri"
#define MEMBER_OUT(m)                                                                    \
    &(m)->user_id, (m)->email, sizeof(m)->email, (m)->name, sizeof(m)->name, &(m)->role, \
        &(m)->added_at

int store_member_list(int64_t team, int (*fn)(void *ctx, const struct store_member *m),
                      void *ctx)
{
    struct store_stmt q;
    struct store_member m;
    store__query(&q, "member list",
                 MEMBER_SELECT " WHERE m.team_id = ? ORDER BY m.added_at, m.user_id", "i",
                 team);
    while (store__next(&q, MEMBER_FMT, MEMBER_OUT(&m)) && fn(ctx, &m) == 0)
        ;
    return store__end(&q);
}

static int member_get(int64_t team, int64_t user, struct store_member *out)
{
    return store__get("member get",
                      MEMBER_SELECT " WHERE m.team_id = ? AND m.user_id = ?", "ii", team,
                      user, MEMBER_FMT, MEMBER_OUT(out));
}

int store_member_add(int64_t team, const char *email, enum store_role role,
                     struct store_member *out)
{
    int rc = store__begin();
    if (rc != STORE_OK)
        return rc;
    /* STORE_CONFLICT when already a member (the primary key), NOTFOUND without a user. */
    rc = store__exec(STORE_NOTFOUND, "member add",
                     "INSERT INTO members (team_id, user_id, role, added_at)"
                     " SELECT ?, id, ?, ? FROM users WHERE email = ?",
                     "itit", team, store_role_name(role), store__now(), email);
    struct store_user u;
    if (rc == STORE_OK)
        rc = store_user_by_email(email, &u, NULL, 0);
    if (rc == STORE_OK)
        rc = member_get(team, u.id, out);
    return store__commit(rc);
}

int store_member_set(int64_t team, int64_t user, enum store_role role,
                     struct store_member *out)
{
    int rc = store__begin();
    if (rc != STORE_OK)
        return rc;
    rc = member_get(team, user, out);
    if (rc == STORE_OK && out->role == STORE_OWNER && role != STORE_OWNER) {
        /* Keep at least one owner. */
        int owners = 0;
        rc = store__get(
            "owner count",
            "SELECT count(*) FROM members WHERE team_id = ? AND role = 'owner'", "i",
            team, "d", &owners);
        if (rc == STORE_OK && owners <= 1)
            rc = STORE_CONFLICT;
    }
    if (rc == STORE_OK && role == STORE_ROLE_NONE)
        rc = store__exec(STORE_OK, "member set",
                         "DELETE FROM members WHERE team_id = ? AND user_id = ?", "ii",
                         team, user);
    else if (rc == STORE_OK)
        rc = store__exec(
            STORE_OK, "member set",
            "UPDATE members SET role = ?3 WHERE team_id = ?1 AND user_id = ?2", "iit",
            team, user, store_role_name(role));
    if (rc == STORE_OK)
        out->role = role;
    return store__commit(rc);
}

/* ------------------------------------------------------------------------------------ */
/* Projects                                                                             */
/* ------------------------------------------------------------------------------------ */

#define PROJECT_COLUMNS                                                                  \
    "p.id, p.team_id, p.name, p.created_at, p.created_by, p.updated_at"
#define PROJECT_RETURNING "id, team_id, name, created_at, created_by, updated_at"
#define PROJECT_FMT       "iisiii"
#define PROJECT_OUT(p)                                                                   \
    &(p)->id, &(p)->team_id, (p)->name, sizeof(p)->name, &(p)->created_at,               \
        &(p)->created_by, &(p)->updated_at

int store_project_create(int64_t team, int64_t user, const char *name,
                         struct store_project *out)
{
    out->role = STORE_ROLE_NONE;
    return store__get(
        "project create",
        "INSERT INTO projects (team_id, name, created_at, created_by,"
        " updated_at) VALUES (?1, ?2, ?3, ?4, ?3) RETURNING " PROJECT_RETURNING,
        "itii", team, name, store__now(), user, PROJECT_FMT, PROJECT_OUT(out));
}

int store_project_get(int64_t project, int64_t user, struct store_project *out)
{
    return store__get("project get",
                      "SELECT " PROJECT_COLUMNS ", m.role FROM projects p"
                      STORE_MEMBER_OF("p.team_id") " WHERE p.id = ?",
                      "ii", user, project, PROJECT_FMT "r", PROJECT_OUT(out), &out->role);
}

int store_project_list(int64_t team, int (*fn)(void *ctx, const struct store_project *p),
                       void *ctx)
{
    struct store_stmt q;
    struct store_project p = {.role = STORE_ROLE_NONE};
    store__query(&q, "project list",
                 "SELECT " PROJECT_COLUMNS " FROM projects p WHERE p.team_id = ?"
                 " ORDER BY p.id",
                 "i", team);
    while (store__next(&q, PROJECT_FMT, PROJECT_OUT(&p)) && fn(ctx, &p) == 0)
        ;
    return store__end(&q);
}

/* Rename; `out` keeps the caller's role. */
int store_project_rename(int64_t project, const char *name, struct store_project *out)
{
    return store__get("project rename",
                      "UPDATE projects SET name = ?, updated_at = ? WHERE id = ?"
                      " RETURNING " PROJECT_RETURNING,
                      "tii", name, store__now(), project, PROJECT_FMT, PROJECT_OUT(out));
}

int store_project_delete(int64_t project)
{
    return store__exec(STORE_NOTFOUND, "project delete",
                       "DELETE FROM projects WHERE id = ?", "i", project);
}
