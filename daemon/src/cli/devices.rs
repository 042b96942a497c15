//! `foldmold devices`: the Silhouette cutters on USB (with model and state) and the serial ports (for GRBL).

use foldmold_drivers::gpgl::reply::Status;
use foldmold_drivers::gpgl::{GpglOptions, Session};
use foldmold_drivers::usb::{self, FoundCutter};
use std::time::Duration;

/// Arguments of `foldmold devices`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Do not open the cutters to ask their state (only list what the bus shows).
    #[arg(long)]
    pub no_probe: bool,
}

fn state(status: Status) -> &'static str {
    match status {
        Status::Ready => "ready",
        Status::Busy => "busy",
        Status::NoMedia => "no media loaded",
        Status::Paused => "paused",
        Status::PowerUp => "just powered up",
    }
}

/// Opens a cutter briefly and asks its state and firmware.
fn probe(c: &FoundCutter) -> String {
    let which = c
        .serial
        .clone()
        .unwrap_or_else(|| format!("{}-{}", c.bus, c.address));
    let options = GpglOptions {
        status_timeout: Duration::from_secs(2),
        ..GpglOptions::default()
    };
    match usb::open_cutter(Some(&which)) {
        Ok((link, model)) => match Session::start(link, model, options) {
            Ok(s) => {
                let fw = s
                    .firmware
                    .map(|f| format!(", firmware {} {}", f.model, f.version.unwrap_or_default()))
                    .unwrap_or_default();
                format!("{}{fw}", state(s.status))
            }
            Err(e) => format!("did not answer properly: {e}"),
        },
        Err(e) => format!("cannot open: {e}"),
    }
}

/// Runs `foldmold devices`.
pub fn run(args: Args) -> anyhow::Result<()> {
    println!("Cutters on USB:");
    match usb::list_cutters() {
        Ok(found) if found.is_empty() => {
            println!("  none (a Silhouette shows as USB vendor 0b4d or 3844)")
        }
        Ok(found) => {
            for c in &found {
                let model = c.model.map_or_else(
                    || format!("unknown model (USB {:04x}:{:04x})", c.vendor, c.product),
                    |m| format!("{} [{}]", m.display, m.name),
                );
                let st = match (&c.problem, args.no_probe) {
                    (Some(p), _) => p.clone(),
                    (None, true) => "not probed".into(),
                    (None, false) => probe(c),
                };
                println!("  {:<20} {model}: {st}", c.id());
            }
        }
        Err(e) => println!("  cannot scan USB: {e}"),
    }
    println!("Serial ports (for --device grbl:PORT):");
    match serialport::available_ports() {
        Ok(ports) if ports.is_empty() => println!("  none"),
        Ok(mut ports) => {
            ports.sort_by(|a, b| a.port_name.cmp(&b.port_name));
            for p in ports {
                let kind = match p.port_type {
                    serialport::SerialPortType::UsbPort(u) => format!(
                        "USB {:04x}:{:04x}{}",
                        u.vid,
                        u.pid,
                        u.product.map(|s| format!(" {s}")).unwrap_or_default()
                    ),
                    serialport::SerialPortType::PciPort => "PCI".into(),
                    serialport::SerialPortType::BluetoothPort => "Bluetooth".into(),
                    serialport::SerialPortType::Unknown => "unknown".into(),
                };
                println!("  grbl:{:<20} {kind}", p.port_name);
            }
        }
        Err(e) => println!("  cannot list serial ports: {e}"),
    }
    println!("Simulator: sim (always there)");
    Ok(())
}
