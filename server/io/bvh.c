/*
 * BVH motion capture text in (io layer, liblkio.a): the lexer and the parser of the
 * HIERARCHY and MOTION blocks, from memory or from a file (include/lk/bvh.h). What
 * happens to a parsed file, forward kinematics to the character, is the core's
 * (server/core/mocap.c).
 */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "lk/bvh.h"
#include "lk/io.h"

/* ---------------------------------------------------------------- lexer */

struct lexer {
    const char *p, *end;
    int line;
};

struct token {
    const char *s;
    size_t n;
    int line;
};

static int is_blank(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

/* Next whitespace-delimited token, across lines. Returns 0 at the end of the text. */
static int next_token(struct lexer *lx, struct token *t)
{
    while (lx->p < lx->end && (is_blank(*lx->p) || *lx->p == '\n')) {
        if (*lx->p == '\n')
            lx->line++;
        lx->p++;
    }
    if (lx->p >= lx->end)
        return 0;
    t->s = lx->p;
    t->line = lx->line;
    while (lx->p < lx->end && !is_blank(*lx->p) && *lx->p != '\n')
        lx->p++;
    t->n = (size_t)(lx->p - t->s);
    return 1;
}

/* Next token on the current line only. Returns 0 at the end of the line. */
static int line_token(struct lexer *lx, struct token *t)
{
    while (lx->p < lx->end && is_blank(*lx->p))
        lx->p++;
    if (lx->p >= lx->end || *lx->p == '\n')
        return 0;
    return next_token(lx, t);
}

static int tok_is(const struct token *t, const char *word)
{
    size_t n = strlen(word);
    return t->n == n && strncasecmp(t->s, word, n) == 0;
}

/* Parse a finite number from a token. 0 or -1. */
static int tok_number(const struct token *t, double *out)
{
    char buf[64];
    if (t->n == 0 || t->n >= sizeof buf)
        return -1;
    memcpy(buf, t->s, t->n);
    buf[t->n] = '\0';
    char *e;
    errno = 0;
    double v = strtod(buf, &e);
    if (*e || errno == ERANGE || !isfinite(v))
        return -1;
    *out = v;
    return 0;
}

/* A token quoted for messages: at most 40 characters, control characters replaced. */
static const char *quote(const struct token *t, char *buf, size_t cap)
{
    size_t n = t->n < cap - 1 ? t->n : cap - 1;
    if (n > 40)
        n = 40;
    for (size_t i = 0; i < n; i++)
        buf[i] = isprint((unsigned char)t->s[i]) ? t->s[i] : '?';
    buf[n] = '\0';
    return buf;
}

/* ---------------------------------------------------------------- parser */

struct parser {
    struct lexer lx;
    struct lk_bvh *b;
    int cap;
    struct lk_error *err;
};

static int perr(struct parser *ps, int line, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* Record "line N: <message>" as LK_EFORMAT (first error wins). */
static int perr(struct parser *ps, int line, const char *fmt, ...)
{
    char msg[160];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    return lk_error_set(ps->err, LK_EFORMAT, line, NULL, "line %d: %s", line, msg);
}

/* Whether `n` bytes of `s` are valid UTF-8 without NUL or control characters: joint
 * names become component ids, which the assembly format must be able to carry. */
static int plain_name(const char *s, size_t n)
{
    const unsigned char *u = (const unsigned char *)s;
    for (size_t i = 0; i < n;) {
        unsigned c = u[i];
        size_t len = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
        if (len == 0 || i + len > n || (len == 1 && (c < 0x20 || c == 0x7f)))
            return 0;
        for (size_t k = 1; k < len; k++)
            if ((u[i + k] & 0xc0) != 0x80)
                return 0;
        if ((len == 2 && c < 0xc2) || (len == 3 && c == 0xe0 && u[i + 1] < 0xa0) ||
            (len == 4 && (c > 0xf4 || (c == 0xf0 && u[i + 1] < 0x90))))
            return 0; /* overlong or beyond U+10FFFF */
        i += len;
    }
    return n > 0;
}

static int add_joint(struct parser *ps, const char *name, size_t n, int parent, int end,
                     int line)
{
    struct lk_bvh *b = ps->b;
    if (!end && !plain_name(name, n))
        return lk_error_set(ps->err, LK_EFORMAT, line, NULL,
                            "line %d: a joint name must be printable UTF-8 text", line);
    if (b->n_joints >= LK_BVH_MAX_JOINTS)
        return lk_error_set(ps->err, LK_ETOOBIG, line, NULL, "line %d: more than %d joints",
                            line, LK_BVH_MAX_JOINTS);
    if (b->n_joints == ps->cap) {
        int cap = ps->cap ? 2 * ps->cap : 32;
        struct lk_bvh_joint *j = realloc(b->joints, (size_t)cap * sizeof *j);
        if (!j)
            return lk_error_set(ps->err, LK_ENOMEM, -1, NULL, "out of memory");
        b->joints = j;
        ps->cap = cap;
    }
    struct lk_bvh_joint *j = &b->joints[b->n_joints];
    memset(j, 0, sizeof *j);
    j->parent = parent;
    j->end_site = end;
    j->line = line;
    j->first = b->n_channels;
    if (end) {
        const char *pn = b->joints[parent].name;
        size_t k = 0;
        for (int i = 0; i < b->n_joints; i++)
            if (b->joints[i].end_site && b->joints[i].parent == parent)
                k++;
        j->name = malloc(strlen(pn) + 16);
        if (j->name) {
            if (k == 0)
                sprintf(j->name, "%s:end", pn);
            else
                sprintf(j->name, "%s:end%zu", pn, k + 1);
        }
    } else {
        j->name = malloc(n + 1);
        if (j->name) {
            memcpy(j->name, name, n);
            j->name[n] = '\0';
        }
    }
    if (!j->name)
        return lk_error_set(ps->err, LK_ENOMEM, -1, NULL, "out of memory");
    b->n_joints++;
    return b->n_joints - 1;
}

/*
 * One node after its ROOT / JOINT / End Site keyword and name: "{ OFFSET x y z
 * [CHANNELS n ...] children... }". Recursion depth is bounded by LK_BVH_MAX_JOINTS.
 */
static int parse_node(struct parser *ps, int self, int depth)
{
    struct token t;
    char q[48];
    struct lk_bvh_joint *j = &ps->b->joints[self];
    int line = j->line, end = j->end_site;
    if (depth > 256)
        return perr(ps, line, "hierarchy nested deeper than 256 levels");
    if (!next_token(&ps->lx, &t))
        return perr(ps, ps->lx.line, "file ends inside the hierarchy");
    if (!tok_is(&t, "{"))
        return perr(ps, t.line, "expected '{', got '%s'", quote(&t, q, sizeof q));
    int have_offset = 0, have_channels = 0, children = 0;
    for (;;) {
        if (!next_token(&ps->lx, &t))
            return perr(ps, ps->lx.line, "file ends inside the hierarchy (missing '}')");
        j = &ps->b->joints[self];
        if (tok_is(&t, "}")) {
            if (!have_offset)
                return perr(ps, t.line, "'%s' has no OFFSET", j->name);
            if (!end && children == 0)
                return perr(ps, t.line, "joint '%s' has no children and no End Site", j->name);
            return 0;
        }
        if (tok_is(&t, "OFFSET")) {
            if (have_offset)
                return perr(ps, t.line, "second OFFSET in '%s'", j->name);
            for (int k = 0; k < 3; k++) {
                struct token v;
                if (!line_token(&ps->lx, &v))
                    return perr(ps, t.line, "OFFSET needs 3 numbers, got %d", k);
                if (tok_number(&v, &j->offset[k]))
                    return perr(ps, v.line, "OFFSET value '%s' is not a number",
                                quote(&v, q, sizeof q));
            }
            struct token extra;
            if (line_token(&ps->lx, &extra))
                return perr(ps, t.line, "OFFSET has more than 3 numbers");
            have_offset = 1;
        } else if (tok_is(&t, "CHANNELS")) {
            if (end)
                return perr(ps, t.line, "an End Site has no CHANNELS");
            if (have_channels || children)
                return perr(ps, t.line, "CHANNELS of '%s' misplaced or repeated", j->name);
            struct token v;
            double cnt;
            if (!line_token(&ps->lx, &v) || tok_number(&v, &cnt) || cnt != floor(cnt) ||
                cnt < 0 || cnt > 6)
                return perr(ps, t.line, "CHANNELS needs a count from 0 to 6");
            int n = (int)cnt, k = 0;
            unsigned seen = 0;
            while (line_token(&ps->lx, &v)) {
                static const char *const names[6] = {"Xposition", "Yposition", "Zposition",
                                                     "Xrotation", "Yrotation", "Zrotation"};
                int c = -1;
                for (int m = 0; m < 6; m++)
                    if (tok_is(&v, names[m]))
                        c = m;
                if (c < 0)
                    return perr(ps, v.line, "unknown channel '%s'", quote(&v, q, sizeof q));
                if (seen & (1u << c))
                    return perr(ps, v.line, "channel '%s' listed twice",
                                quote(&v, q, sizeof q));
                seen |= 1u << c;
                if (k < 6)
                    j->channels[k] = (enum lk_bvh_channel)c;
                k++;
            }
            if (k != n)
                return perr(ps, t.line, "CHANNELS %d lists %d channel names", n, k);
            j->n_channels = n;
            j->first = ps->b->n_channels;
            ps->b->n_channels += n;
            have_channels = 1;
        } else if (tok_is(&t, "JOINT") || tok_is(&t, "End")) {
            if (end)
                return perr(ps, t.line, "an End Site cannot have children");
            if (!have_offset)
                return perr(ps, t.line, "'%s' needs its OFFSET before its children", j->name);
            int is_end = tok_is(&t, "End");
            struct token name;
            int kwline = t.line;
            if (!line_token(&ps->lx, &name))
                return perr(ps, kwline, "%s",
                            is_end ? "expected 'End Site'" : "JOINT needs a name");
            if (is_end && !tok_is(&name, "Site"))
                return perr(ps, kwline, "expected 'End Site', got 'End %s'",
                            quote(&name, q, sizeof q));
            if (!is_end) {
                if (tok_is(&name, "{") || tok_is(&name, "}"))
                    return perr(ps, kwline, "JOINT needs a name");
                for (int i = 0; i < ps->b->n_joints; i++)
                    if (strlen(ps->b->joints[i].name) == name.n &&
                        memcmp(ps->b->joints[i].name, name.s, name.n) == 0)
                        return perr(ps, kwline, "joint name '%s' used twice (first on line %d)",
                                    ps->b->joints[i].name, ps->b->joints[i].line);
            }
            int c = add_joint(ps, name.s, name.n, self, is_end, kwline);
            if (c < 0)
                return c;
            int rc = parse_node(ps, c, depth + 1);
            if (rc)
                return rc;
            children++;
        } else {
            return perr(ps, t.line, "unexpected '%s' in the hierarchy (inside '%.40s')",
                        quote(&t, q, sizeof q), j->name);
        }
    }
}

static int parse_motion(struct parser *ps)
{
    struct token t, v;
    char q[48];
    struct lk_bvh *b = ps->b;
    double x;
    if (!next_token(&ps->lx, &t) || !tok_is(&t, "Frames:"))
        return perr(ps, ps->lx.line, "expected 'Frames:' after MOTION");
    if (!line_token(&ps->lx, &v) || tok_number(&v, &x) || x != floor(x) || x < 1 || x > 1e7)
        return perr(ps, t.line, "'Frames:' needs a positive integer");
    b->n_frames = (int)x;
    if (!next_token(&ps->lx, &t) || !tok_is(&t, "Frame"))
        return perr(ps, ps->lx.line, "expected 'Frame Time:'");
    if (!line_token(&ps->lx, &v) || !tok_is(&v, "Time:"))
        return perr(ps, t.line, "expected 'Frame Time:'");
    if (!line_token(&ps->lx, &v) || tok_number(&v, &b->frame_time) || !(b->frame_time > 0))
        return perr(ps, t.line, "'Frame Time:' needs a positive number");
    if ((double)b->n_frames * b->n_channels > 2e8)
        return lk_error_set(ps->err, LK_ETOOBIG, t.line, NULL,
                            "line %d: %d frames x %d channels is too much motion", t.line,
                            b->n_frames, b->n_channels);
    b->data = malloc((size_t)b->n_frames * (size_t)b->n_channels * sizeof *b->data);
    if (!b->data)
        return lk_error_set(ps->err, LK_ENOMEM, -1, NULL, "out of memory");
    /* Skip the rest of the Frame Time line. */
    if (line_token(&ps->lx, &v))
        return perr(ps, v.line, "unexpected '%s' after Frame Time", quote(&v, q, sizeof q));
    int f = 0;
    while (f < b->n_frames) {
        /* Move to the next non-blank line. */
        while (ps->lx.p < ps->lx.end && (is_blank(*ps->lx.p) || *ps->lx.p == '\n')) {
            if (*ps->lx.p == '\n')
                ps->lx.line++;
            ps->lx.p++;
        }
        if (ps->lx.p >= ps->lx.end)
            return perr(ps, ps->lx.line, "the file ends after %d of %d frames (truncated?)", f,
                        b->n_frames);
        int line = ps->lx.line, k = 0;
        double *row = b->data + (size_t)f * b->n_channels;
        while (line_token(&ps->lx, &v)) {
            if (k < b->n_channels && tok_number(&v, &row[k])) {
                return perr(ps, line, "frame %d, channel %d: '%s' is not a number", f, k + 1,
                            quote(&v, q, sizeof q));
            }
            k++;
        }
        if (k < b->n_channels && ps->lx.p >= ps->lx.end)
            return perr(ps, line, "the file ends inside frame %d (%d of %d values; truncated?)",
                        f, k, b->n_channels);
        if (k != b->n_channels)
            return perr(ps, line, "frame %d has %d values, the hierarchy has %d channels", f, k,
                        b->n_channels);
        f++;
    }
    if (next_token(&ps->lx, &t))
        return perr(ps, t.line, "data after the last of the %d frames given by 'Frames:'",
                    b->n_frames);
    return 0;
}

int lk_bvh_parse(const char *text, size_t len, struct lk_bvh *out, struct lk_error *err)
{
    memset(out, 0, sizeof *out);
    if (len > LK_BVH_MAX_BYTES)
        return lk_error_set(err, LK_ETOOBIG, -1, NULL, "file is larger than %u bytes",
                            LK_BVH_MAX_BYTES);
    struct parser ps = {.lx = {text, text + len, 1}, .b = out, .err = err};
    struct token t;
    char q[48];
    int rc = 0;
    /* A UTF-8 byte order mark is allowed. */
    if (len >= 3 && memcmp(text, "\xEF\xBB\xBF", 3) == 0)
        ps.lx.p += 3;
    if (!next_token(&ps.lx, &t)) {
        rc = perr(&ps, 1, "the file is empty");
        goto out;
    }
    if (!tok_is(&t, "HIERARCHY")) {
        rc = perr(&ps, t.line, "expected HIERARCHY, got '%s'", quote(&t, q, sizeof q));
        goto out;
    }
    for (;;) {
        if (!next_token(&ps.lx, &t)) {
            rc = perr(&ps, ps.lx.line, "the file ends before MOTION");
            goto out;
        }
        if (tok_is(&t, "MOTION"))
            break;
        if (!tok_is(&t, "ROOT")) {
            rc = perr(&ps, t.line, "expected ROOT or MOTION, got '%s'", quote(&t, q, sizeof q));
            goto out;
        }
        struct token name;
        if (!line_token(&ps.lx, &name)) {
            rc = perr(&ps, t.line, "ROOT needs a name");
            goto out;
        }
        int r = add_joint(&ps, name.s, name.n, -1, 0, t.line);
        if (r < 0 || (rc = parse_node(&ps, r, 0))) {
            rc = r < 0 ? r : rc;
            goto out;
        }
    }
    if (out->n_joints == 0) {
        rc = perr(&ps, t.line, "MOTION before any ROOT");
        goto out;
    }
    if (out->n_channels == 0) {
        rc = perr(&ps, t.line, "the hierarchy has no channels");
        goto out;
    }
    rc = parse_motion(&ps);
out:
    if (rc)
        lk_bvh_release(out);
    return rc;
}

int lk_bvh_read_file(const char *path, struct lk_bvh *out, struct lk_error *err)
{
    size_t len;
    memset(out, 0, sizeof *out);
    char *text = lk_io_slurp(path, LK_BVH_MAX_BYTES, &len, err);
    if (!text)
        return err ? err->code : LK_EINVAL;
    int rc = lk_bvh_parse(text, len, out, err);
    free(text);
    return rc;
}
