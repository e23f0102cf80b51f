/*
 * Multi-plane characters over HTTP: POST /api/v1/characters/motion simulates a
 * linkage-character document (lk/character.h, docs/CHARACTER.md) whose linkages are
 * given inline, for the browser's 3D preview. Stateless: nothing is stored.
 */
#include "http/handlers.h"
#include "lk/character.h"

int http_h_character_motion(struct http_request *rq)
{
    json_t *doc = http_body(rq, "character");
    struct lk_character c;
    struct lk_error err;
    int rc = lk_character_from_json(doc, NULL, &c, &err);
    if (rc == LK_ENOMEM)
        return http_internal(rq, "character read");
    if (rc) {
        char field[128];
        snprintf(field, sizeof field, "character%s", err.path[0] == '$' ? err.path + 1 : "");
        return http_error_field(rq, 422, "invalid_character", field, "%s", err.text);
    }
    json_t *motion = lk_character_motion(&c, &err);
    lk_character_release(&c);
    if (!motion) {
        if (err.code == LK_ENOMEM)
            return http_internal(rq, "character motion");
        return http_error(rq, 422, "simulation_failed", "%s", err.text);
    }
    return http_json(rq, 200, json_pack("{s:o}", "motion", motion));
}
