-- Who stopped a job or its running sheet, when, why, and which of the two ('job' or 'sheet').
ALTER TABLE jobs ADD COLUMN stopped_by TEXT;
ALTER TABLE jobs ADD COLUMN stop_reason TEXT;
ALTER TABLE jobs ADD COLUMN stopped_at TEXT;
ALTER TABLE jobs ADD COLUMN stop_scope TEXT;
