//! Strict mock devices behind the same traits as the real ones, for tests (ours and the daemon's).

pub mod cameo;

pub use cameo::{MockCameo, MockConfig, MockCut, MockUsbDevice, Violation};
