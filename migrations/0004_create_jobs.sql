-- Optimization jobs. A job belongs to the team and user that queued it. Workers take a
-- lease: `lease_token` is a fencing token incremented at every acquisition, and a worker
-- writes progress, checkpoints and results only with `WHERE lease_token = ?`, so a job
-- whose lease was taken over is never written by two workers. `checkpoint` holds the
-- optimizer state after the last finished generation (opaque to SQL).

CREATE TABLE jobs (
    id                INTEGER PRIMARY KEY,
    team_id           INTEGER NOT NULL REFERENCES teams(id) ON DELETE CASCADE,
    user_id           INTEGER NOT NULL REFERENCES users(id),
    design_id         INTEGER NOT NULL REFERENCES designs(id) ON DELETE CASCADE,
    step_id           INTEGER NOT NULL REFERENCES steps(id) ON DELETE CASCADE,
    state             TEXT NOT NULL DEFAULT 'queued'
                      CHECK (state IN ('queued', 'running', 'paused', 'done', 'failed',
                                       'cancelled')),
    priority          INTEGER NOT NULL DEFAULT 0,
    not_before        INTEGER NOT NULL DEFAULT 0,
    evals             INTEGER NOT NULL CHECK (evals > 0),
    seed              INTEGER NOT NULL,
    params            TEXT NOT NULL DEFAULT '{}', -- further optimizer options (JSON)
    lease_owner       TEXT,
    lease_token       INTEGER NOT NULL DEFAULT 0,
    lease_expires     INTEGER,
    checkpoint        BLOB,
    checkpoint_at     INTEGER,
    progress          TEXT NOT NULL DEFAULT '{}', -- generation, evaluations, best... (JSON)
    result_step       INTEGER REFERENCES steps(id) ON DELETE SET NULL,
    error             TEXT,
    cancel_requested  INTEGER NOT NULL DEFAULT 0,
    pause_requested   INTEGER NOT NULL DEFAULT 0,
    created_at        INTEGER NOT NULL,
    updated_at        INTEGER NOT NULL,
    started_at        INTEGER,
    finished_at       INTEGER
) STRICT;

CREATE INDEX jobs_runnable ON jobs(state, not_before, priority);
CREATE INDEX jobs_team ON jobs(team_id, state);
CREATE INDEX jobs_design ON jobs(design_id);
