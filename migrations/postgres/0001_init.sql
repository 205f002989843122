-- The store's schema on Postgres: tasks, jobs, designs, CMA-ES generations with their
-- checkpoints, candidates, artifacts, and the work queue. Times are unix milliseconds from
-- the database's clock, so that workers on different machines share one clock.

CREATE TABLE tasks (
    id BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    name TEXT NOT NULL,
    spec TEXT NOT NULL,
    idempotency_key TEXT UNIQUE,
    created_ms BIGINT NOT NULL
);

CREATE TABLE jobs (
    id BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    task_id BIGINT NOT NULL REFERENCES tasks (id),
    options TEXT NOT NULL,
    state TEXT NOT NULL CHECK (state IN ('queued', 'running', 'done', 'failed', 'canceled')),
    stage TEXT NOT NULL,
    result TEXT,
    error TEXT,
    created_ms BIGINT NOT NULL,
    updated_ms BIGINT NOT NULL
);

CREATE TABLE designs (
    id BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    job_id BIGINT NOT NULL REFERENCES jobs (id),
    design TEXT NOT NULL,
    created_ms BIGINT NOT NULL
);

CREATE TABLE generations (
    job_id BIGINT NOT NULL REFERENCES jobs (id),
    idx INTEGER NOT NULL,
    checkpoint TEXT NOT NULL,
    best DOUBLE PRECISION NOT NULL,
    mean DOUBLE PRECISION NOT NULL,
    worst DOUBLE PRECISION NOT NULL,
    created_ms BIGINT NOT NULL,
    PRIMARY KEY (job_id, idx)
);

CREATE TABLE candidates (
    job_id BIGINT NOT NULL REFERENCES jobs (id),
    generation INTEGER NOT NULL,
    idx INTEGER NOT NULL,
    parameters TEXT NOT NULL,
    score DOUBLE PRECISION,
    status TEXT NOT NULL CHECK (status IN ('pending', 'scored', 'failed')),
    reason TEXT,
    worker TEXT,
    seconds DOUBLE PRECISION,
    PRIMARY KEY (job_id, generation, idx)
);

CREATE TABLE artifacts (
    id BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    job_id BIGINT NOT NULL REFERENCES jobs (id),
    name TEXT NOT NULL,
    media_type TEXT NOT NULL,
    location TEXT NOT NULL,
    bytes BIGINT NOT NULL,
    created_ms BIGINT NOT NULL,
    UNIQUE (job_id, name)
);

CREATE TABLE queue (
    id BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    kind TEXT NOT NULL,
    payload TEXT NOT NULL,
    state TEXT NOT NULL CHECK (state IN ('queued', 'leased', 'done', 'dead')),
    attempts INTEGER NOT NULL DEFAULT 0,
    max_attempts INTEGER NOT NULL,
    run_after_ms BIGINT NOT NULL,
    lease_token BIGINT NOT NULL DEFAULT 0,
    lease_expires_ms BIGINT,
    worker TEXT,
    result TEXT,
    last_error TEXT,
    idempotency_key TEXT UNIQUE,
    created_ms BIGINT NOT NULL,
    updated_ms BIGINT NOT NULL
);

CREATE INDEX queue_ready ON queue (kind, run_after_ms, id) WHERE state = 'queued';
CREATE INDEX queue_leased ON queue (lease_expires_ms) WHERE state = 'leased';
