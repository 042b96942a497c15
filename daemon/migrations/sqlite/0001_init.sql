-- People and their bearer tokens (stored as SHA-256 hex, never in clear).
CREATE TABLE people (
    name         TEXT PRIMARY KEY,
    role         TEXT NOT NULL CHECK (role IN ('maker', 'operator', 'admin')),
    token_sha256 TEXT NOT NULL UNIQUE,
    created_at   TEXT NOT NULL,
    revoked_at   TEXT
);

-- Jobs: one mold each. `state` only changes through guarded updates that also append to `events`.
CREATE TABLE jobs (
    id                    INTEGER PRIMARY KEY AUTOINCREMENT,
    state                 TEXT NOT NULL,
    owner                 TEXT NOT NULL,
    created_at            TEXT NOT NULL,
    updated_at            TEXT NOT NULL,
    mesh_file             TEXT,
    mesh_sha256           TEXT,
    mesh_bytes            INTEGER,
    settings              TEXT NOT NULL,
    pattern_sha256        TEXT,
    device                TEXT,
    progress              REAL NOT NULL DEFAULT 0,
    paused                INTEGER NOT NULL DEFAULT 0,
    pages                 INTEGER,
    pages_cut             INTEGER NOT NULL DEFAULT 0,
    warnings              TEXT NOT NULL DEFAULT '[]',
    report                TEXT,
    error                 TEXT,
    generation_started_at TEXT,
    generated_at          TEXT,
    generation_s          REAL,
    cut_started_at        TEXT,
    finished_at           TEXT,
    cut_s                 REAL
);
CREATE INDEX jobs_by_state ON jobs (state, id);
CREATE INDEX jobs_by_owner ON jobs (owner, id);

-- Append-only history of every job and device change; its ids are the ids of `/events`.
CREATE TABLE events (
    id         INTEGER PRIMARY KEY AUTOINCREMENT,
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
CREATE TRIGGER events_are_append_only_update BEFORE UPDATE ON events
BEGIN
    SELECT RAISE(ABORT, 'events are append-only');
END;
CREATE TRIGGER events_are_append_only_delete BEFORE DELETE ON events
BEGIN
    SELECT RAISE(ABORT, 'events are append-only');
END;

-- The devices this daemon drives, as last seen.
CREATE TABLE devices (
    id          TEXT PRIMARY KEY,
    model       TEXT NOT NULL,
    state       TEXT NOT NULL,
    current_job INTEGER,
    last_error  TEXT,
    updated_at  TEXT NOT NULL
);
