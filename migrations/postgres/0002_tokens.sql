-- API tokens (only their SHA-256 is kept; the secret is shown once, when made), each with
-- its own rate limit; the token that submitted each job (NULL: submitted over gRPC or with
-- auth off); and a job's version, raised by every change to what the API shows of it, so
-- that a reader can tell in one indexed lookup whether its copy is current.

CREATE TABLE tokens (
    id BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    hash TEXT NOT NULL UNIQUE,
    admin INTEGER NOT NULL CHECK (admin IN (0, 1)),
    rate_per_minute INTEGER NOT NULL CHECK (rate_per_minute > 0),
    created_ms BIGINT NOT NULL,
    revoked_ms BIGINT
);

ALTER TABLE jobs ADD COLUMN owner_token BIGINT REFERENCES tokens (id);
ALTER TABLE jobs ADD COLUMN version BIGINT NOT NULL DEFAULT 0;
CREATE INDEX jobs_owner ON jobs (owner_token, id);
