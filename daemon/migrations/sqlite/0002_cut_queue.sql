-- Cuts waiting for their device, in order (`seq`, lowest first). A job is in at most one queue; its row goes when
-- the job starts cutting, ends or is deleted. Starting the first cut of a queue still needs an operator's
-- "material loaded": the queue only keeps the order.
CREATE TABLE cut_queue (
    job_id       INTEGER PRIMARY KEY REFERENCES jobs (id) ON DELETE CASCADE,
    device       TEXT NOT NULL,
    seq          INTEGER NOT NULL,
    page         INTEGER,
    overrides    TEXT NOT NULL DEFAULT '{}',
    requested_by TEXT NOT NULL,
    requested_at TEXT NOT NULL
);
CREATE INDEX cut_queue_by_device ON cut_queue (device, seq);
