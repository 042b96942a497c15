-- The PostgreSQL twin of sqlite/0001_init.sql, plus what several daemons sharing one database need:
-- the daemons and their leases, which daemon owns each device, content-addressed files, requests to a device's
-- daemon, and NOTIFY triggers so every daemon hears of new events and requests.

-- People and their bearer tokens (stored as SHA-256 hex, never in clear).
CREATE TABLE people (
    name         TEXT PRIMARY KEY,
    role         TEXT NOT NULL CHECK (role IN ('maker', 'operator', 'admin')),
    token_sha256 TEXT NOT NULL UNIQUE,
    created_at   TEXT NOT NULL,
    revoked_at   TEXT
);

-- Jobs: one mold each. `state` only changes through guarded updates that also append to `events`.
-- `claimed_by` is the daemon generating it (so only that daemon, or the others once it is gone, requeue it).
CREATE TABLE jobs (
    id                    BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    state                 TEXT NOT NULL,
    owner                 TEXT NOT NULL,
    created_at            TEXT NOT NULL,
    updated_at            TEXT NOT NULL,
    mesh_file             TEXT,
    mesh_sha256           TEXT,
    mesh_bytes            BIGINT,
    settings              TEXT NOT NULL,
    pattern_sha256        TEXT,
    device                TEXT,
    progress              DOUBLE PRECISION NOT NULL DEFAULT 0,
    paused                BOOLEAN NOT NULL DEFAULT FALSE,
    pages                 BIGINT,
    pages_cut             BIGINT NOT NULL DEFAULT 0,
    warnings              TEXT NOT NULL DEFAULT '[]',
    report                TEXT,
    error                 TEXT,
    generation_started_at TEXT,
    generated_at          TEXT,
    generation_s          DOUBLE PRECISION,
    cut_started_at        TEXT,
    finished_at           TEXT,
    cut_s                 DOUBLE PRECISION,
    claimed_by            TEXT
);
CREATE INDEX jobs_by_state ON jobs (state, id);
CREATE INDEX jobs_by_owner ON jobs (owner, id);

-- Append-only history of every job and device change; its ids are the ids of `/events`. Rows are appended under
-- a transaction-level advisory lock, so ids become visible in increasing order and a reader never skips one.
CREATE TABLE events (
    id         BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    at         TEXT NOT NULL,
    actor      TEXT NOT NULL,
    subject    TEXT NOT NULL CHECK (subject IN ('job', 'device')),
    subject_id TEXT NOT NULL,
    kind       TEXT NOT NULL,
    from_state TEXT,
    to_state   TEXT,
    message    TEXT
);
CREATE INDEX events_by_subject ON events (subject, subject_id, id);

CREATE FUNCTION events_are_append_only() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    RAISE EXCEPTION 'events are append-only';
END;
$$;
CREATE TRIGGER events_are_append_only_update BEFORE UPDATE ON events
    FOR EACH ROW EXECUTE FUNCTION events_are_append_only();
CREATE TRIGGER events_are_append_only_delete BEFORE DELETE ON events
    FOR EACH ROW EXECUTE FUNCTION events_are_append_only();
CREATE TRIGGER events_are_append_only_truncate BEFORE TRUNCATE ON events
    FOR EACH STATEMENT EXECUTE FUNCTION events_are_append_only();

CREATE FUNCTION events_notify() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    PERFORM pg_notify('foldmold_events', NEW.id::text);
    RETURN NULL;
END;
$$;
CREATE TRIGGER events_notify AFTER INSERT ON events FOR EACH ROW EXECUTE FUNCTION events_notify();

-- The daemons sharing this database. A daemon renews `lease_until` (database clock) with its heartbeat; once it
-- has run out, another daemon sets `down_at` (once) and takes its devices offline and its cuts to `interrupted`.
CREATE TABLE daemons (
    id          TEXT PRIMARY KEY,
    lease_until TIMESTAMPTZ NOT NULL,
    started_at  TEXT NOT NULL,
    seen_at     TEXT NOT NULL,
    down_at     TEXT
);

-- Every device of the workshop, as last seen, with the daemon that drives it.
CREATE TABLE devices (
    id          TEXT PRIMARY KEY,
    model       TEXT NOT NULL,
    state       TEXT NOT NULL,
    current_job BIGINT,
    last_error  TEXT,
    updated_at  TEXT NOT NULL,
    daemon      TEXT,
    view        TEXT
);

-- Uploaded meshes and made patterns by SHA-256, so any daemon can generate or cut any job.
CREATE TABLE blobs (
    sha256 TEXT PRIMARY KEY,
    bytes  BYTEA NOT NULL
);

-- What one daemon asks of a device driven by another: the owner claims the request, does it and answers.
CREATE TABLE device_requests (
    id         BIGINT GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    daemon     TEXT NOT NULL,
    device     TEXT NOT NULL,
    action     TEXT NOT NULL,
    job        BIGINT NOT NULL,
    person     TEXT NOT NULL,
    body       TEXT NOT NULL,
    state      TEXT NOT NULL DEFAULT 'pending' CHECK (state IN ('pending', 'taken', 'answered', 'expired')),
    status     INTEGER,
    answer     TEXT,
    created_at TEXT NOT NULL
);
CREATE INDEX device_requests_pending ON device_requests (daemon, state, id);

CREATE FUNCTION device_requests_notify() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    PERFORM pg_notify('foldmold_requests', NEW.daemon || ' ' || NEW.id::text || ' ' || NEW.state);
    RETURN NULL;
END;
$$;
CREATE TRIGGER device_requests_notify AFTER INSERT OR UPDATE ON device_requests
    FOR EACH ROW EXECUTE FUNCTION device_requests_notify();
