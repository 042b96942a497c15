//! FoldMold's cutter drivers.
//!
//! Data flows one way: a [`foldmold_core::plan::Plan`] and per-kind [`ToolSettings`] go in, bytes go out over a
//! [`Link`]. Protocol code is generic over the link, so the same code drives a real device (USB, serial) or a
//! strict mock that behaves like the real machine. A [`Cutter`] runs a whole job and is what the daemon uses.
#![deny(missing_docs)]

pub mod cutter;
pub mod gpgl;
pub mod grbl;
pub mod link;
pub mod mock;
pub mod serial;
pub mod sim;
pub mod usb;

pub use cutter::{
    CutControl, CutError, CutJob, CutReport, Cutter, DeviceInfo, DeviceState, Progress,
    ToolSettings,
};
pub use link::{Link, LinkError};
