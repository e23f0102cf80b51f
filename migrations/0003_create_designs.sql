-- Design sessions. A design holds a tree of steps; every change adds a step whose parent
-- is the step it was made from, and nothing is overwritten. `current_step` moves along
-- the tree (undo, redo, branch); `version` increments on every change (optimistic
-- concurrency). The root step holds the input assembly, the design's target.

CREATE TABLE designs (
    id            INTEGER PRIMARY KEY,
    project_id    INTEGER NOT NULL REFERENCES projects(id) ON DELETE CASCADE,
    name          TEXT NOT NULL,
    version       INTEGER NOT NULL DEFAULT 1,
    root_step     INTEGER REFERENCES steps(id),
    current_step  INTEGER REFERENCES steps(id),
    created_at    INTEGER NOT NULL,
    created_by    INTEGER NOT NULL REFERENCES users(id),
    updated_at    INTEGER NOT NULL
) STRICT;

CREATE INDEX designs_project ON designs(project_id);

CREATE TABLE steps (
    id                INTEGER PRIMARY KEY,
    design_id         INTEGER NOT NULL REFERENCES designs(id) ON DELETE CASCADE,
    parent_id         INTEGER REFERENCES steps(id) ON DELETE CASCADE,
    kind              TEXT NOT NULL
                      CHECK (kind IN ('input', 'candidate', 'auxiliary', 'optimize', 'upload')),
    assembly          TEXT NOT NULL,              -- linkage-assembly document (JSON)
    motors_remaining  TEXT NOT NULL DEFAULT '[]', -- ids of joint motors left (JSON array)
    summary           TEXT NOT NULL DEFAULT '{}', -- what the step did (JSON object)
    created_at        INTEGER NOT NULL,
    created_by        INTEGER REFERENCES users(id)
) STRICT;

CREATE INDEX steps_design ON steps(design_id, id);
CREATE INDEX steps_parent ON steps(parent_id);
