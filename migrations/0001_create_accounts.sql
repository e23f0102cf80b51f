-- Accounts: users with argon2id password hashes, and the tokens that authenticate them
-- (browser sessions and long-lived API tokens). Only the SHA-256 of a token is stored.
-- Times are unix seconds (UTC).

CREATE TABLE users (
    id          INTEGER PRIMARY KEY,
    email       TEXT NOT NULL UNIQUE COLLATE NOCASE,
    name        TEXT NOT NULL,
    password    TEXT NOT NULL,          -- argon2id PHC string
    created_at  INTEGER NOT NULL
) STRICT;

CREATE TABLE tokens (
    id            INTEGER PRIMARY KEY,
    user_id       INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
    kind          TEXT NOT NULL CHECK (kind IN ('session', 'api')),
    name          TEXT NOT NULL DEFAULT '',
    hash          BLOB NOT NULL UNIQUE CHECK (length(hash) = 32),
    created_at    INTEGER NOT NULL,
    last_used_at  INTEGER NOT NULL,
    expires_at    INTEGER NOT NULL,     -- absolute expiry
    idle_seconds  INTEGER NOT NULL,     -- idle expiry: last_used_at + idle_seconds
    revoked_at    INTEGER
) STRICT;

CREATE INDEX tokens_user ON tokens(user_id, kind);
