-- Jobs run by the Slurm executor (server/jobs/slurm.c). A leased job is submitted with
-- sbatch as a `linkage job-run` batch run that authenticates with a token scoped to this
-- job's job-run routes; only the token's SHA-256 is kept, and it is cleared (revoked) when
-- the run's lease ends. `slurm_job` is the Slurm job id of the current (or last) batch
-- run, `slurm_state` what squeue last said of it, and `slurm_failures` how many batch
-- runs in a row died without progress (each is resubmitted from the checkpoint; a
-- progress write resets the count, and at a limit the job fails).

ALTER TABLE jobs ADD COLUMN slurm_job INTEGER;
ALTER TABLE jobs ADD COLUMN slurm_state TEXT;
ALTER TABLE jobs ADD COLUMN slurm_failures INTEGER NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN runner_hash BLOB
    CHECK (runner_hash IS NULL OR length(runner_hash) = 32);

CREATE INDEX jobs_slurm ON jobs(state, slurm_job) WHERE slurm_job IS NOT NULL;
