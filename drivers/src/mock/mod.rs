//! Strict mock devices that behave like the real machines, for tests and benches.

pub mod grbl;
