/*
 * Tests of the linkage-assembly reader and writer (server/io/assembly_json.c): every
 * malformed fixture under tests/data/assembly/invalid gives exactly its expected message,
 * unknown fields survive a rewrite, and writing then reading changes nothing.
 */
#include <dirent.h>
#include <stdlib.h>
#include <string.h>

#include "../test.h"
#include "lk/io.h"

static char *read_all(const char *path, size_t *len)
{
    struct lk_error err;
    return lk_io_slurp(path, 64u << 20, len, &err);
}

static int cmp_str(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

TEST(io_invalid_fixtures)
{
    const char *dir = test_path(test_data_dir(), "assembly/invalid");
    DIR *d = opendir(dir);
    ASSERT(d != NULL);
    char *names[256];
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)) && n < 256)
        if (e->d_name[0] != '.' && e->d_type == DT_DIR)
            names[n++] = strdup(e->d_name);
    closedir(d);
    qsort(names, (size_t)n, sizeof *names, cmp_str);
    ASSERT(n >= 30);
    int bad = 0;
    for (int i = 0; i < n; i++) {
        char path[1024];
        size_t len, elen;
        snprintf(path, sizeof path, "%s/%s/input.json", dir, names[i]);
        char *text = read_all(path, &len);
        snprintf(path, sizeof path, "%s/%s/error", dir, names[i]);
        char *want = read_all(path, &elen);
        ASSERT(text && want);
        while (elen > 0 && want[elen - 1] == '\n')
            want[--elen] = '\0';
        struct lk_assembly a;
        struct lk_error err;
        int rc = lk_io_read_assembly(text, len, &a, &err);
        char got[400];
        snprintf(got, sizeof got, "%s: %s", err.path, err.text);
        if (rc == 0 || strcmp(got, want) != 0) {
            fprintf(stderr, "  %s: rc %d\n    got  %s\n    want %s\n", names[i], rc, got,
                    want);
            bad++;
        }
        ASSERT(a.n_comps == 0 && a.comps == NULL); /* left empty */
        free(text);
        free(want);
        free(names[i]);
    }
    ASSERT_EQ(bad, 0);
    return 0;
}

/* The document as canonical text, for comparing two documents. */
static char *canon(const json_t *doc)
{
    return json_dumps(doc, JSON_COMPACT | JSON_SORT_KEYS | JSON_REAL_PRECISION(17));
}

/* Equal as documents, where an integer and the same real count as equal. */
static int same_document(const json_t *a, const json_t *b)
{
    char *x = canon(a), *y = canon(b);
    json_t *e1 = json_loads(x, JSON_DECODE_INT_AS_REAL, NULL);
    json_t *e2 = json_loads(y, JSON_DECODE_INT_AS_REAL, NULL);
    int same = e1 && e2 && json_equal(e1, e2);
    if (!same)
        fprintf(stderr, "  documents differ:\n    %.400s\n    %.400s\n", x, y);
    free(x);
    free(y);
    json_decref(e1);
    json_decref(e2);
    return same;
}

TEST(io_roundtrip_keeps_unknown_fields)
{
    size_t len;
    char *text = read_all(test_path(test_shared_dir(), "characters/satyr-leg.json"), &len);
    ASSERT(text);
    json_t *doc = json_loadb(text, len, 0, NULL);
    ASSERT(doc);
    /* Unknown fields at every level, and a target. */
    json_object_set_new(doc, "x-studio", json_pack("{s:i,s:[s]}", "rev", 7, "tags", "leg"));
    json_t *c0 = json_array_get(json_object_get(doc, "components"), 1);
    json_object_set_new(c0, "color", json_string("#c33"));
    json_object_set_new(json_array_get(json_object_get(doc, "pins"), 0), "boss",
                        json_real(4.5));
    json_object_set_new(json_array_get(json_object_get(doc, "motors"), 3), "gear",
                        json_pack("{s:i}", "teeth", 24));
    json_object_set_new(json_array_get(json_object_get(doc, "markers"), 0), "label",
                        json_string("toe"));
    json_t *track = json_array();
    for (int j = 0; j < 100; j++)
        json_array_append_new(track, json_pack("[f,f]", j * 0.5, -j * 0.25));
    json_object_set_new(doc, "target",
                        json_pack("{s:i,s:f,s:{s:o},s:s}", "samples", 100,
                                  "characteristic_length", 94.9, "markers", "foot-tip", track,
                                  "source", "mocap"));
    struct lk_assembly a, b;
    struct lk_error err;
    ASSERT_EQ(lk_io_assembly_from_json(doc, &a, &err), 0);
    ASSERT_EQ(a.has_target, 1);
    ASSERT_EQ(a.target.n_markers, 1);
    char *out = lk_io_write_assembly(&a);
    ASSERT(out);
    json_t *back = json_loads(out, 0, NULL);
    ASSERT(back);
    ASSERT(same_document(doc, back));
    /* Read again: the same assembly. */
    ASSERT_EQ(lk_io_read_assembly(out, strlen(out), &b, &err), 0);
    char *out2 = lk_io_write_assembly(&b);
    ASSERT_STR_EQ(out2, out);
    free(out);
    free(out2);
    free(text);
    json_decref(doc);
    json_decref(back);
    lk_assembly_release(&a);
    lk_assembly_release(&b);
    return 0;
}

/* Every shared character reads and rewrites to the same document. */
TEST(io_characters_roundtrip)
{
    const char *names[] = {"arm-wave.json",   "dragon-neck.json", "dragon-tail.json",
                           "dragon-wing.json", "lanternino.json",  "satyr-leg.json"};
    for (size_t i = 0; i < sizeof names / sizeof *names; i++) {
        size_t len;
        char path[512];
        snprintf(path, sizeof path, "characters/%s", names[i]);
        char *text = read_all(test_path(test_shared_dir(), path), &len);
        ASSERT(text);
        struct lk_assembly a;
        struct lk_error err;
        ASSERT_EQ(lk_io_read_assembly(text, len, &a, &err), 0);
        char *out = lk_io_write_assembly(&a);
        json_t *d1 = json_loads(text, 0, NULL), *d2 = json_loads(out, 0, NULL);
        ASSERT(d1 && d2);
        ASSERT(same_document(d1, d2));
        json_decref(d1);
        json_decref(d2);
        free(out);
        free(text);
        lk_assembly_release(&a);
    }
    return 0;
}

/* Nesting exactly at the limit parses; one level deeper is refused. */
TEST(io_nesting_limit)
{
    char buf[256];
    struct lk_error err;
    int k = 0;
    for (int i = 0; i < LK_IO_MAX_DEPTH; i++)
        buf[k++] = '[';
    for (int i = 0; i < LK_IO_MAX_DEPTH; i++)
        buf[k++] = ']';
    json_t *ok = lk_io_parse(buf, (size_t)k, &err);
    ASSERT(ok != NULL);
    json_decref(ok);
    k = 0;
    for (int i = 0; i <= LK_IO_MAX_DEPTH; i++)
        buf[k++] = '[';
    for (int i = 0; i <= LK_IO_MAX_DEPTH; i++)
        buf[k++] = ']';
    lk_error_clear(&err);
    ASSERT(lk_io_parse(buf, (size_t)k, &err) == NULL);
    ASSERT_CONTAINS(err.text, "nesting deeper than 32");
    /* Brackets inside strings do not count. */
    const char *s = "{\"a\":\"[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[\"}";
    json_t *st = lk_io_parse(s, strlen(s), &err);
    ASSERT(st != NULL);
    json_decref(st);
    return 0;
}

/* A document over the size limit is refused before parsing, one at the limit is parsed. */
TEST(io_size_limit)
{
    size_t n = LK_IO_MAX_DOCUMENT + 1;
    char *buf = malloc(n);
    ASSERT(buf);
    memset(buf, ' ', n);
    buf[0] = '{';
    buf[n - 1] = '}';
    struct lk_assembly a;
    struct lk_error err;
    ASSERT_EQ(lk_io_read_assembly(buf, n, &a, &err), LK_ETOOBIG);
    ASSERT_CONTAINS(err.text, "more than the limit");
    /* One byte less: parsed (and found empty). */
    buf[n - 2] = '}';
    ASSERT_EQ(lk_io_read_assembly(buf, n - 1, &a, &err), LK_EFORMAT);
    ASSERT_CONTAINS(err.text, "empty object");
    free(buf);
    return 0;
}
