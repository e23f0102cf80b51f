/*
 * Teams, members and projects over HTTP. Access: any member reads; editors create and
 * rename projects; owners manage members and delete projects; a member may leave. The
 * last owner can be neither removed nor demoted. Someone outside the team gets 404 for
 * the team and everything in it.
 */
#include <string.h>

#include "http/handlers.h"
#include "http/http_access.h"
#include "store/store.h"

static json_t *team_json(const struct store_team *t)
{
    return json_pack("{s:o, s:s, s:o, s:s}", "id", http_id_json(t->id), "name", t->name,
                     "created_at", http_time_json(t->created_at), "role",
                     store_role_name(t->role));
}

static json_t *member_json(const struct store_member *m)
{
    return json_pack("{s:o, s:s, s:s, s:s, s:o}", "user", http_id_json(m->user_id),
                     "email", m->email, "name", m->name, "role", store_role_name(m->role),
                     "added_at", http_time_json(m->added_at));
}

static json_t *project_json(const struct store_project *p)
{
    json_t *o = json_pack("{s:o, s:o, s:s, s:o, s:o, s:o}", "id", http_id_json(p->id),
                          "team", http_id_json(p->team_id), "name", p->name, "created_at",
                          http_time_json(p->created_at), "updated_at",
                          http_time_json(p->updated_at), "created_by",
                          http_id_json(p->created_by));
    if (o && p->role != STORE_ROLE_NONE)
        json_object_set_new(o, "role", json_string(store_role_name(p->role)));
    return o;
}

/* ------------------------------------------------------------------------------------ */
/* Teams                                                                                */
/* ------------------------------------------------------------------------------------ */

int http_h_team_create(struct http_request *rq)
{
    const char *name = json_string_value(http_body(rq, "name"));
    if (http_check_string(rq, "name", name, 1, STORE_NAME_MAX) != 0)
        return rq->status;
    struct store_team t;
    if (store_team_create(rq->user_id, name, &t) != STORE_OK)
        return http_internal(rq, "team create");
    return http_json(rq, 201, json_pack("{s:o}", "team", team_json(&t)));
}

static int add_team(void *ctx, const struct store_team *t)
{
    return json_array_append_new(ctx, team_json(t));
}

int http_h_team_list(struct http_request *rq)
{
    json_t *list = json_array();
    int rc = store_team_list(rq->user_id, add_team, list);
    return http_list(rq, "teams", list, rc, "team list");
}

static int add_member(void *ctx, const struct store_member *m)
{
    return json_array_append_new(ctx, member_json(m));
}

int http_h_team_get(struct http_request *rq)
{
    struct store_team t;
    if (http_team_load(rq, &t) != 0)
        return rq->status;
    json_t *members = json_array();
    if (!members || store_member_list(t.id, add_member, members) != STORE_OK) {
        json_decref(members);
        return http_internal(rq, "member list");
    }
    json_t *team = team_json(&t);
    json_object_set_new(team, "members", members);
    return http_json(rq, 200, json_pack("{s:o}", "team", team));
}

/* ------------------------------------------------------------------------------------ */
/* Members                                                                              */
/* ------------------------------------------------------------------------------------ */

static int parse_role(struct http_request *rq, enum store_role *out)
{
    const char *s = json_string_value(http_body(rq, "role"));
    *out = store_role_parse(s);
    if (*out == STORE_ROLE_NONE)
        return http_error_field(rq, 422, "invalid_field", "role",
                                "'role' must be owner, editor or viewer");
    return 0;
}

int http_h_member_add(struct http_request *rq)
{
    struct store_team t;
    if (http_team_load(rq, &t) != 0)
        return rq->status;
    if (http_require_role(rq, t.role, STORE_OWNER) != 0)
        return rq->status;
    char email[STORE_EMAIL_MAX + 1];
    enum store_role role;
    if (http_body_email(rq, email, sizeof email) != 0 || parse_role(rq, &role) != 0)
        return rq->status;
    struct store_member m;
    int rc = store_member_add(t.id, email, role, &m);
    if (rc == STORE_NOTFOUND)
        return http_error_field(rq, 404, "user_not_found", "email",
                                "no user has this email");
    if (rc == STORE_CONFLICT)
        return http_error_field(rq, 409, "already_member", "email",
                                "this user is already a member");
    if (rc != STORE_OK)
        return http_internal(rq, "member add");
    return http_json(rq, 201, json_pack("{s:o}", "member", member_json(&m)));
}

static int member_change(struct http_request *rq, int removing)
{
    struct store_team t;
    int64_t user;
    if (http_team_load(rq, &t) != 0)
        return rq->status;
    if (http_param_id(rq, "user", "member", &user) != 0)
        return rq->status;
    enum store_role role = STORE_ROLE_NONE;
    int leaving = removing && user == rq->user_id;
    if (!leaving && http_require_role(rq, t.role, STORE_OWNER) != 0)
        return rq->status;
    if (!removing && parse_role(rq, &role) != 0)
        return rq->status;
    struct store_member m;
    int rc = store_member_set(t.id, user, role, &m);
    if (rc == STORE_NOTFOUND)
        return http_error(rq, 404, "not_found", "member '%lld' not found",
                          (long long)user);
    if (rc == STORE_CONFLICT)
        return http_error(rq, 409, "last_owner", "a team must keep at least one owner");
    if (rc != STORE_OK)
        return http_internal(rq, "member change");
    if (removing)
        return http_no_content(rq);
    return http_json(rq, 200, json_pack("{s:o}", "member", member_json(&m)));
}

int http_h_member_update(struct http_request *rq)
{
    return member_change(rq, 0);
}

int http_h_member_delete(struct http_request *rq)
{
    return member_change(rq, 1);
}

/* ------------------------------------------------------------------------------------ */
/* Projects                                                                             */
/* ------------------------------------------------------------------------------------ */

int http_h_project_create(struct http_request *rq)
{
    struct store_team t;
    if (http_team_load(rq, &t) != 0)
        return rq->status;
    if (http_require_role(rq, t.role, STORE_EDITOR) != 0)
        return rq->status;
    const char *name = json_string_value(http_body(rq, "name"));
    if (http_check_string(rq, "name", name, 1, STORE_NAME_MAX) != 0)
        return rq->status;
    struct store_project p;
    if (store_project_create(t.id, rq->user_id, name, &p) != STORE_OK)
        return http_internal(rq, "project create");
    p.role = t.role;
    return http_json(rq, 201, json_pack("{s:o}", "project", project_json(&p)));
}

static int add_project(void *ctx, const struct store_project *p)
{
    return json_array_append_new(ctx, project_json(p));
}

int http_h_project_list(struct http_request *rq)
{
    struct store_team t;
    if (http_team_load(rq, &t) != 0)
        return rq->status;
    json_t *list = json_array();
    int rc = store_project_list(t.id, add_project, list);
    return http_list(rq, "projects", list, rc, "project list");
}

int http_h_project_get(struct http_request *rq)
{
    struct store_project p;
    if (http_project_load(rq, &p) != 0)
        return rq->status;
    return http_json(rq, 200, json_pack("{s:o}", "project", project_json(&p)));
}

int http_h_project_update(struct http_request *rq)
{
    struct store_project p;
    if (http_project_load(rq, &p) != 0)
        return rq->status;
    if (http_require_role(rq, p.role, STORE_EDITOR) != 0)
        return rq->status;
    const char *name = json_string_value(http_body(rq, "name"));
    if (http_check_string(rq, "name", name, 1, STORE_NAME_MAX) != 0)
        return rq->status;
    int rc = store_project_rename(p.id, name, &p);
    if (rc == STORE_NOTFOUND)
        return http_error(rq, 404, "not_found", "project '%lld' not found",
                          (long long)p.id);
    if (rc != STORE_OK)
        return http_internal(rq, "project rename");
    return http_json(rq, 200, json_pack("{s:o}", "project", project_json(&p)));
}

int http_h_project_delete(struct http_request *rq)
{
    struct store_project p;
    if (http_project_load(rq, &p) != 0)
        return rq->status;
    if (http_require_role(rq, p.role, STORE_OWNER) != 0)
        return rq->status;
    int rc = store_project_delete(p.id);
    if (rc != STORE_OK && rc != STORE_NOTFOUND)
        return http_internal(rq, "project delete");
    return http_no_content(rq);
}
