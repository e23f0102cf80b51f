-- The last candidate search made on each design step, so that a commit can name a
-- candidate by its index ("commit a candidate from a search made on the same step").
-- A new search on the same step replaces the row.

CREATE TABLE searches (
    design_id   INTEGER NOT NULL REFERENCES designs(id) ON DELETE CASCADE,
    step_id     INTEGER NOT NULL REFERENCES steps(id) ON DELETE CASCADE,
    motor       TEXT NOT NULL,
    candidates  TEXT NOT NULL,          -- JSON array, as the API answered it
    made_by     INTEGER NOT NULL REFERENCES users(id),
    created_at  INTEGER NOT NULL,
    PRIMARY KEY (design_id, step_id)
) STRICT, WITHOUT ROWID;

CREATE INDEX searches_step ON searches(step_id);
