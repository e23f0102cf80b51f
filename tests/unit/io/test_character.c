/*
 * Tests of multi-plane characters (server/io/character.c): the Dragon example reads,
 * simulates validly, and places every linkage's markers on its plane at the shifted
 * sample, checked against the linkages' own motion computed here; bad documents are
 * refused with their path.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "../test.h"
#include "lk/character.h"

#define DRAGON "docs/examples/dragon/dragon.json"

TEST(character_dragon_motion_in_3d)
{
    struct lk_character c;
    struct lk_error err;
    ASSERT_EQ(lk_character_read(DRAGON, &c, &err), 0);
    ASSERT_EQ(c.n, 4);
    ASSERT_EQ(c.linkages[1].shift, 25); /* pi / 2 of 100 samples */
    ASSERT_EQ(c.linkages[3].ratio, 2);
    json_t *doc = lk_character_motion(&c, &err);
    ASSERT(doc);
    ASSERT(json_is_true(json_object_get(doc, "valid")));
    int N = c.samples;
    for (int i = 0; i < c.n; i++) {
        const struct lk_part_linkage *p = &c.linkages[i];
        struct lk_motion m;
        struct lk_sim_options opt = {.samples = N};
        ASSERT_EQ(lk_simulate(&p->assembly, &opt, &m, &err), 0);
        /* The plane is orthonormal. */
        const double *x = p->placement.x_axis, *y = p->placement.y_axis;
        ASSERT_NEAR(x[0] * y[0] + x[1] * y[1] + x[2] * y[2], 0, 1e-12);
        for (int k = 0; k < p->assembly.n_markers; k++) {
            char key[256];
            snprintf(key, sizeof key, "%s/%s", p->id, p->assembly.markers[k].id);
            json_t *track = json_object_get(json_object_get(doc, "markers"), key);
            ASSERT(json_array_size(track) == (size_t)N);
            for (int j = 0; j < N; j += 7) {
                int s = ((p->ratio * j + p->shift) % N + N) % N;
                const double *w = m.markers + ((size_t)s * m.n_markers + k) * 2;
                json_t *pt = json_array_get(track, (size_t)j);
                for (int a = 0; a < 3; a++) {
                    double want = p->placement.origin[a] + w[0] * x[a] + w[1] * y[a];
                    ASSERT_NEAR(json_real_value(json_array_get(pt, (size_t)a)), want, 1e-6);
                }
            }
        }
        lk_motion_release(&m);
    }
    /* The two wings mirror each other across the body's middle plane (z = 0). */
    json_t *l = json_object_get(json_object_get(doc, "markers"), "left-wing/radius-tip");
    json_t *r = json_object_get(json_object_get(doc, "markers"), "right-wing/radius-tip");
    for (int j = 0; j < N; j++) {
        json_t *a = json_array_get(l, (size_t)j), *b = json_array_get(r, (size_t)j);
        ASSERT_NEAR(json_real_value(json_array_get(a, 1)), json_real_value(json_array_get(b, 1)),
                    1e-9);
        ASSERT_NEAR(json_real_value(json_array_get(a, 2)), -json_real_value(json_array_get(b, 2)),
                    1e-9);
    }
    json_decref(doc);
    lk_character_release(&c);
    return 0;
}

static int read_text(const char *text, struct lk_error *err)
{
    char path[] = "/tmp/lk-character-XXXXXX";
    int fd = mkstemp(path);
    if (fd < 0)
        return -1;
    FILE *f = fdopen(fd, "w");
    fputs(text, f);
    fclose(f);
    struct lk_character c;
    int rc = lk_character_read(path, &c, err);
    if (rc == 0)
        lk_character_release(&c);
    remove(path);
    return rc;
}

TEST(character_bad_documents)
{
    struct lk_error err;
    ASSERT(read_text("{\"format\":\"linkage-assembly\",\"version\":1}", &err) != 0);
    ASSERT_STR_EQ(err.path, "$.format");
    ASSERT(read_text("{\"format\":\"linkage-character\",\"version\":1,\"linkages\":[]}", &err) != 0);
    ASSERT_STR_EQ(err.path, "$.linkages");
    ASSERT(read_text("{\"format\":\"linkage-character\",\"version\":1,\"linkages\":[{\"id\":\"a\","
                     "\"file\":\"nope.json\"}]}",
                     &err) != 0);
    ASSERT_CONTAINS(err.text, "nope.json");
    char doc[8192], cwd[4096];
    if (!getcwd(cwd, sizeof cwd))
        return 1;
    const char *cases[][2] = {
        {"\"placement\":{\"x_axis\":[1,0,0],\"y_axis\":[2,0,0]}", "span a plane"},
        {"\"ratio\":0", "non-zero integer"},
        {"\"ratio\":1.5", "non-zero integer"},
        {"\"phase\":\"late\"", "phase must be a number"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
        snprintf(doc, sizeof doc,
                 "{\"format\":\"linkage-character\",\"version\":1,\"linkages\":[{\"id\":\"a\","
                 "\"file\":\"%s/docs/examples/dragon/neck.json\",%s}]}",
                 cwd, cases[i][0]);
        ASSERT(read_text(doc, &err) != 0);
        ASSERT_CONTAINS(err.text, cases[i][1]);
        ASSERT_STR_EQ(err.path, "$.linkages[0]");
    }
    return 0;
}
