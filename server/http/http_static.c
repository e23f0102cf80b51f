/*
 * Static files of the front end (--web DIR): GET and HEAD only, index.html for a
 * directory, a content type by extension, and no way out of the directory. The request
 * path (already percent-decoded by libmicrohttpd) is refused if any segment is "." or
 * "..", holds a backslash or starts with '.', and the resolved file must still lie under
 * the web directory after symlinks are followed.
 */
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "http/handlers.h"

static char web_root[PATH_MAX];
static size_t web_root_len;

int http_static_init(const char *dir)
{
    web_root[0] = '\0';
    web_root_len = 0;
    if (!dir || !*dir)
        return 0;
    if (!realpath(dir, web_root)) {
        web_root[0] = '\0';
        return -1;
    }
    web_root_len = strlen(web_root);
    return 0;
}

void http_static_release(void)
{
    web_root[0] = '\0';
    web_root_len = 0;
}

static const struct {
    const char *ext, *type;
} types[] = {
    {".html", "text/html; charset=utf-8"},
    {".htm", "text/html; charset=utf-8"},
    {".js", "text/javascript; charset=utf-8"},
    {".mjs", "text/javascript; charset=utf-8"},
    {".css", "text/css; charset=utf-8"},
    {".json", "application/json"},
    {".map", "application/json"},
    {".svg", "image/svg+xml"},
    {".png", "image/png"},
    {".jpg", "image/jpeg"},
    {".jpeg", "image/jpeg"},
    {".gif", "image/gif"},
    {".webp", "image/webp"},
    {".ico", "image/x-icon"},
    {".wasm", "application/wasm"},
    {".txt", "text/plain; charset=utf-8"},
    {".woff2", "font/woff2"},
};

static const char *content_type(const char *path)
{
    const char *dot = strrchr(path, '.');
    const char *slash = strrchr(path, '/');
    if (dot && (!slash || dot > slash))
        for (size_t i = 0; i < sizeof types / sizeof types[0]; i++)
            if (strcasecmp(dot, types[i].ext) == 0)
                return types[i].type;
    return "application/octet-stream";
}

/* Every segment of `url` is a plain name. */
static int safe_path(const char *url)
{
    if (url[0] != '/' || strchr(url, '\\'))
        return 0;
    for (const char *p = url; *p; p++) {
        if (*p != '/')
            continue;
        if (p[1] == '.')
            return 0; /* ".", "..", and hidden files */
        if ((unsigned char)p[1] < 0x20 && p[1] != '\0')
            return 0;
    }
    for (const char *p = url; *p; p++)
        if ((unsigned char)*p < 0x20)
            return 0;
    /* The front end's development files are not part of the site. */
    static const char *const private_prefix[] = {"/node_modules/", "/test/", "/package.json",
                                                 "/package-lock.json"};
    for (size_t i = 0; i < sizeof private_prefix / sizeof *private_prefix; i++)
        if (strncmp(url, private_prefix[i], strlen(private_prefix[i])) == 0)
            return 0;
    return 1;
}

static int not_found(struct http_request *rq)
{
    return http_error(rq, 404, "not_found", "no such file");
}

int http_static(struct http_request *rq)
{
    if (!web_root_len || !safe_path(rq->url))
        return not_found(rq);
    char path[PATH_MAX], real[PATH_MAX];
    size_t ul = strlen(rq->url);
    int n = snprintf(path, sizeof path, "%s%s%s", web_root, rq->url,
                     rq->url[ul - 1] == '/' ? "index.html" : "");
    if (n < 0 || (size_t)n >= sizeof path)
        return not_found(rq);
    if (!realpath(path, real))
        return not_found(rq);
    if (strncmp(real, web_root, web_root_len) != 0 || real[web_root_len] != '/')
        return not_found(rq);
    struct stat sb;
    if (stat(real, &sb) != 0)
        return not_found(rq);
    if (S_ISDIR(sb.st_mode)) {
        /* A directory without its trailing slash: redirect so relative links work. */
        char loc[PATH_MAX];
        snprintf(loc, sizeof loc, "%s/", rq->url);
        http_add_header(rq, "Location", loc);
        return http_text(rq, 301, "text/plain; charset=utf-8", "moved\n", 6);
    }
    if (!S_ISREG(sb.st_mode))
        return not_found(rq);
    int fd = open(real, O_RDONLY | O_CLOEXEC);
    if (fd < 0)
        return not_found(rq);
    http_add_header(rq, "Cache-Control", "no-cache");
    return http_file(rq, fd, (uint64_t)sb.st_size, content_type(real));
}
