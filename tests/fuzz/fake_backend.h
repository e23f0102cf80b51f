/*
 * The fixed account the HTTP harness's fake store knows (fake_backend.c): seeds and the
 * dictionary use these credentials so that fuzzed requests get past authentication.
 */
#ifndef LK_FAKE_BACKEND_H
#define LK_FAKE_BACKEND_H

#define FAKE_USER_ID 1
#define FAKE_EMAIL "fuzz@example.com"
#define FAKE_PASSWORD "correct horse"
#define FAKE_SESSION "lks_fuzzsession"
#define FAKE_SESSION_ID 1
#define FAKE_API_TOKEN "lkt_fuzzapitoken"
#define FAKE_API_TOKEN_ID 2

#endif
