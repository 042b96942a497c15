//! The byte link: the seam between protocol code and the transport.

use std::time::Duration;

/// Why a link operation failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LinkError {
    /// The device went away (unplugged, port closed).
    #[error("the device disconnected: {0}")]
    Disconnected(String),
    /// Nothing could be written within the timeout (the device is not reading).
    #[error("the device did not accept data within {0:?}")]
    WriteTimeout(Duration),
    /// The operating system refused access; the message says what to install or change.
    #[error("permission denied: {0}")]
    Permission(String),
    /// Any other transport error.
    #[error("link error: {0}")]
    Io(String),
}

/// A byte stream to a device: write, and read with a timeout.
pub trait Link: Send {
    /// Writes all of `bytes`, waiting at most `timeout` for the device to take them.
    fn write_all(&mut self, bytes: &[u8], timeout: Duration) -> Result<(), LinkError>;
    /// Reads what the device has sent, waiting at most `timeout` for the first byte. Returns 0 when nothing
    /// arrived in time.
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, LinkError>;
}

impl<L: Link + ?Sized> Link for Box<L> {
    fn write_all(&mut self, bytes: &[u8], timeout: Duration) -> Result<(), LinkError> {
        (**self).write_all(bytes, timeout)
    }
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, LinkError> {
        (**self).read(buf, timeout)
    }
}
