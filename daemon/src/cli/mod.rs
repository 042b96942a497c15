//! One module per subcommand.
pub mod cut;
pub mod devices;
pub mod grbl;
pub mod serve;
pub mod token;
pub mod unfold;
