//! A [`Link`] over a serial port (the `serialport` crate, no libudev): GRBL boards, USB-serial adapters and
//! pseudo-terminals.

use crate::link::{Link, LinkError};
use serialport::{DataBits, FlowControl, Parity, SerialPort, StopBits};
use std::io::{ErrorKind, Read, Write};
use std::time::{Duration, Instant};

/// Serial line settings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SerialConfig {
    /// Baud rate (GRBL 1.1: 115200).
    pub baud: u32,
    /// Data bits: 5–8.
    pub data_bits: u8,
    /// Parity: `'N'`, `'E'` or `'O'`.
    pub parity: char,
    /// Stop bits: 1 or 2.
    pub stop_bits: u8,
}

impl Default for SerialConfig {
    fn default() -> Self {
        SerialConfig {
            baud: 115_200,
            data_bits: 8,
            parity: 'N',
            stop_bits: 1,
        }
    }
}

/// A serial port as a [`Link`].
pub struct SerialLink {
    port: Box<dyn SerialPort>,
    name: String,
}

impl std::fmt::Debug for SerialLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialLink")
            .field("name", &self.name)
            .finish()
    }
}

fn open_error(path: &str, e: serialport::Error) -> LinkError {
    match e.kind() {
        serialport::ErrorKind::NoDevice => {
            LinkError::Io(format!("cannot open {path}: no such serial port ({e}); check the cable and `foldmold devices`"))
        }
        serialport::ErrorKind::Io(ErrorKind::PermissionDenied) => LinkError::Permission(format!(
            "{path}: {e}; add yourself to the group that owns the port (often `dialout`) and log in again"
        )),
        serialport::ErrorKind::Io(ErrorKind::NotFound) => {
            LinkError::Io(format!("cannot open {path}: no such serial port; check the cable and `foldmold devices`"))
        }
        _ => LinkError::Io(format!("{path}: cannot open the serial port: {e}")),
    }
}

impl SerialLink {
    /// Opens `path` (`/dev/ttyUSB0`, `COM3`, a pty) with the given line settings, no flow control.
    pub fn open(path: &str, config: &SerialConfig) -> Result<SerialLink, LinkError> {
        let data_bits = match config.data_bits {
            5 => DataBits::Five,
            6 => DataBits::Six,
            7 => DataBits::Seven,
            8 => DataBits::Eight,
            n => return Err(LinkError::Io(format!("{n} data bits: use 5, 6, 7 or 8"))),
        };
        let parity = match config.parity.to_ascii_uppercase() {
            'N' => Parity::None,
            'E' => Parity::Even,
            'O' => Parity::Odd,
            c => return Err(LinkError::Io(format!("parity {c:?}: use N, E or O"))),
        };
        let stop_bits = match config.stop_bits {
            1 => StopBits::One,
            2 => StopBits::Two,
            n => return Err(LinkError::Io(format!("{n} stop bits: use 1 or 2"))),
        };
        if config.baud == 0 {
            return Err(LinkError::Io(
                "baud rate 0: give the board's rate, e.g. 115200".into(),
            ));
        }
        let port = serialport::new(path, config.baud)
            .data_bits(data_bits)
            .parity(parity)
            .stop_bits(stop_bits)
            .flow_control(FlowControl::None)
            .timeout(Duration::from_millis(100))
            .open()
            .map_err(|e| open_error(path, e))?;
        Ok(SerialLink {
            port,
            name: path.to_string(),
        })
    }

    /// Wraps a port that is already open.
    pub fn from_port(port: Box<dyn SerialPort>) -> SerialLink {
        let name = port.name().unwrap_or_else(|| "serial".into());
        SerialLink { port, name }
    }

    /// The port's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    fn gone(&self, e: std::io::Error) -> LinkError {
        LinkError::Disconnected(format!("{}: {e}", self.name))
    }
}

impl Link for SerialLink {
    fn write_all(&mut self, mut bytes: &[u8], timeout: Duration) -> Result<(), LinkError> {
        let deadline = Instant::now() + timeout;
        while !bytes.is_empty() {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(LinkError::WriteTimeout(timeout));
            }
            self.port
                .set_timeout(left)
                .map_err(|e| LinkError::Io(e.to_string()))?;
            match self.port.write(bytes) {
                Ok(0) => {
                    return Err(LinkError::Disconnected(format!(
                        "{}: the port accepts no data",
                        self.name
                    )))
                }
                Ok(n) => bytes = &bytes[n..],
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) if e.kind() == ErrorKind::TimedOut || e.kind() == ErrorKind::WouldBlock => {
                    return Err(LinkError::WriteTimeout(timeout))
                }
                Err(e) => return Err(self.gone(e)),
            }
        }
        Ok(())
    }

    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, LinkError> {
        self.port
            .set_timeout(timeout.max(Duration::from_millis(1)))
            .map_err(|e| LinkError::Io(e.to_string()))?;
        match self.port.read(buf) {
            // The port said it was readable and then gave nothing: the other end hung up.
            Ok(0) if !buf.is_empty() => Err(LinkError::Disconnected(format!(
                "{}: the port was closed",
                self.name
            ))),
            Ok(n) => Ok(n),
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                ) =>
            {
                Ok(0)
            }
            Err(e) => Err(self.gone(e)),
        }
    }
}
