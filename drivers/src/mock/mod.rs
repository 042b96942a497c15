//! Strict mock devices that behave like the real machines, for tests (ours and the daemon's) and benches.

pub mod cameo;
pub mod grbl;

pub use cameo::{MockCameo, MockConfig, MockCut, MockUsbDevice, Violation};
