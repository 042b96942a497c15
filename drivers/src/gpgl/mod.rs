//! Silhouette cutters over GPGL: the model table, the encoder, reply parsing and the [`GpglCutter`] driver.
//!
//! The protocol reference is `shared/docs/gpgl.md`. The driver is generic over [`crate::Link`], so the same code
//! drives a Cameo over USB ([`crate::usb`]) and the strict mock ([`crate::mock::cameo`]).

mod driver;
pub mod encode;
pub mod model;
pub mod reply;

pub use driver::{estimate_speeds, GpglCutter, GpglOptions, Opener, Session};
pub use encode::{encode, Encoded};
pub use model::{by_name, by_usb_id, Family, Firmware, Model, MODELS};
