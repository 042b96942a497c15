//! GRBL 1.1 lasers: G-code generation, response parsers, the error and alarm tables and the streaming driver.

pub mod codes;
pub mod driver;
pub mod gcode;
pub mod planner;
pub mod response;

pub use driver::{GrblCutter, GrblOptions, GrblProgress, Machine, StreamMode};
pub use gcode::{GcodeOptions, Program};
pub use planner::Motion;
