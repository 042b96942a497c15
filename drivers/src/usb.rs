//! USB: Silhouette cutters over libusb (rusb, with a vendored libusb so no system library is needed).
//!
//! A cutter is found by vendor (0x0B4D, or 0x3844 for the Cameo 5 Alpha) and product id, the kernel's printer
//! driver is detached from interface 0, interface 0 is claimed, and bytes go out on bulk endpoint 0x01 and come
//! back on 0x82 (gpgl.md §1). [`UsbLink`] turns any [`BulkDevice`] (the real one, [`RusbDevice`], or the mock
//! Cameo) into a [`Link`], so the mock exercises the same code path as the machine.

use crate::gpgl::model::{self, Model, VENDOR_GRAPHTEC, VENDOR_SILHOUETTE};
use crate::link::{Link, LinkError};
use rusb::UsbContext;
use std::time::{Duration, Instant};

/// Bulk OUT endpoint of a Silhouette.
pub const EP_OUT: u8 = 0x01;
/// Bulk IN endpoint of a Silhouette.
pub const EP_IN: u8 = 0x82;
/// Bulk packet size at full speed.
pub const PACKET: usize = 64;
/// The udev rule that gives people access to the cutters (shipped in the repository's `systemd/`).
pub const UDEV_RULE: &str = "systemd/99-foldmold-cutters.rules";

/// What a device says about itself (the parts a Silhouette driver looks at).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UsbDescriptor {
    /// Vendor id.
    pub vendor: u16,
    /// Product id.
    pub product: u16,
    /// The serial number string, when it could be read.
    pub serial: Option<String>,
    /// Interface 0's class, subclass and protocol (7, 1, 2 on a Silhouette: bidirectional printer).
    pub interface0: (u8, u8, u8),
    /// Interface 0's bulk endpoint addresses (0x01 OUT and 0x82 IN on a Silhouette).
    pub bulk_endpoints: Vec<u8>,
}

/// Why a bulk transfer failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BulkError {
    /// Nothing moved within the timeout.
    #[error("timed out")]
    Timeout,
    /// The device is gone.
    #[error("no such device (it was unplugged)")]
    NoDevice,
    /// The operating system refused access.
    #[error("access denied")]
    Access,
    /// Anything else.
    #[error("{0}")]
    Other(String),
}

/// A USB device with bulk endpoints: what [`UsbLink`] needs.
pub trait BulkDevice: Send {
    /// The device's descriptors.
    fn descriptor(&self) -> UsbDescriptor;
    /// Detaches any kernel driver from `interface` and claims it.
    fn claim(&mut self, interface: u8) -> Result<(), BulkError>;
    /// One bulk OUT transfer; returns the bytes taken.
    fn write_bulk(
        &mut self,
        endpoint: u8,
        data: &[u8],
        timeout: Duration,
    ) -> Result<usize, BulkError>;
    /// One bulk IN transfer; returns the bytes read.
    fn read_bulk(
        &mut self,
        endpoint: u8,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<usize, BulkError>;
}

/// A claimed Silhouette: bulk OUT 0x01, bulk IN 0x82, as a [`Link`].
#[derive(Debug)]
pub struct UsbLink<D: BulkDevice> {
    device: D,
}

impl<D: BulkDevice> UsbLink<D> {
    /// Checks that the device looks like a Silhouette (bulk 0x01 and 0x82 on interface 0) and claims interface 0.
    pub fn open(mut device: D) -> Result<Self, LinkError> {
        let d = device.descriptor();
        if !(d.bulk_endpoints.contains(&EP_OUT) && d.bulk_endpoints.contains(&EP_IN)) {
            return Err(LinkError::Io(format!(
                "USB device {:04x}:{:04x} has no bulk endpoints 0x01/0x82 on interface 0: not a Silhouette cutter",
                d.vendor, d.product
            )));
        }
        device
            .claim(0)
            .map_err(|e| link_error(e, "claiming interface 0"))?;
        Ok(UsbLink { device })
    }

    /// The device's descriptors.
    pub fn descriptor(&self) -> UsbDescriptor {
        self.device.descriptor()
    }

    /// The underlying device.
    pub fn device(&self) -> &D {
        &self.device
    }
}

fn link_error(e: BulkError, doing: &str) -> LinkError {
    match e {
        BulkError::NoDevice => {
            LinkError::Disconnected(format!("the cutter went away while {doing}"))
        }
        BulkError::Access => LinkError::Permission(permission_hint()),
        BulkError::Timeout => LinkError::Io(format!("timed out while {doing}")),
        BulkError::Other(m) => LinkError::Io(format!("{m} while {doing}")),
    }
}

/// What to do about EACCES.
pub fn permission_hint() -> String {
    format!(
        "this user may not open the cutter's USB device: install {UDEV_RULE} as /etc/udev/rules.d/99-foldmold-cutters.rules, \
         run `udevadm control --reload && udevadm trigger`, then unplug and replug the cutter"
    )
}

impl<D: BulkDevice> Link for UsbLink<D> {
    fn write_all(&mut self, bytes: &[u8], timeout: Duration) -> Result<(), LinkError> {
        // One packet per transfer: a packet is taken whole or not at all, so a timeout never loses track of
        // how much the device has.
        let deadline = Instant::now() + timeout;
        for packet in bytes.chunks(PACKET) {
            let mut sent = 0;
            while sent < packet.len() {
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    return Err(LinkError::WriteTimeout(timeout));
                }
                match self.device.write_bulk(EP_OUT, &packet[sent..], left) {
                    Ok(n) => sent += n,
                    Err(BulkError::Timeout) => return Err(LinkError::WriteTimeout(timeout)),
                    Err(e) => return Err(link_error(e, "writing")),
                }
            }
        }
        Ok(())
    }

    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, LinkError> {
        if buf.is_empty() {
            return Ok(0);
        }
        match self.device.read_bulk(EP_IN, buf, timeout) {
            Ok(n) => Ok(n),
            Err(BulkError::Timeout) => Ok(0),
            Err(e) => Err(link_error(e, "reading")),
        }
    }
}

/// A real device through rusb.
pub struct RusbDevice {
    handle: rusb::DeviceHandle<rusb::Context>,
    descriptor: UsbDescriptor,
}

impl std::fmt::Debug for RusbDevice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RusbDevice")
            .field("descriptor", &self.descriptor)
            .finish()
    }
}

fn bulk_error(e: rusb::Error) -> BulkError {
    match e {
        rusb::Error::Timeout => BulkError::Timeout,
        rusb::Error::NoDevice => BulkError::NoDevice,
        rusb::Error::Access => BulkError::Access,
        other => BulkError::Other(other.to_string()),
    }
}

impl BulkDevice for RusbDevice {
    fn descriptor(&self) -> UsbDescriptor {
        self.descriptor.clone()
    }

    fn claim(&mut self, interface: u8) -> Result<(), BulkError> {
        // usblp (or CUPS) may hold the printer interface; take it over. Errors from the optional steps are
        // ignored, as IS does (gpgl.md §1.3).
        if self.handle.kernel_driver_active(interface).unwrap_or(false) {
            self.handle
                .detach_kernel_driver(interface)
                .map_err(bulk_error)?;
        }
        let _ = self.handle.set_active_configuration(1);
        self.handle.claim_interface(interface).map_err(bulk_error)?;
        let _ = self.handle.set_alternate_setting(interface, 0);
        Ok(())
    }

    fn write_bulk(
        &mut self,
        endpoint: u8,
        data: &[u8],
        timeout: Duration,
    ) -> Result<usize, BulkError> {
        self.handle
            .write_bulk(endpoint, data, timeout.max(Duration::from_millis(1)))
            .map_err(bulk_error)
    }

    fn read_bulk(
        &mut self,
        endpoint: u8,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<usize, BulkError> {
        self.handle
            .read_bulk(endpoint, buf, timeout.max(Duration::from_millis(1)))
            .map_err(bulk_error)
    }
}

impl Drop for RusbDevice {
    fn drop(&mut self) {
        let _ = self.handle.release_interface(0);
    }
}

/// A Silhouette seen on the bus.
#[derive(Debug, Clone, PartialEq)]
pub struct FoundCutter {
    /// USB vendor id.
    pub vendor: u16,
    /// USB product id.
    pub product: u16,
    /// The model, when the product id is known.
    pub model: Option<&'static Model>,
    /// The serial number, when it could be read (needs access to the device).
    pub serial: Option<String>,
    /// Bus number.
    pub bus: u8,
    /// Device address on the bus.
    pub address: u8,
    /// Why the device could not be opened, if it could not (e.g. the permission hint).
    pub problem: Option<String>,
}

impl FoundCutter {
    /// The id used with `--device`: `cameo:SERIAL`, or `cameo:BUS-ADDRESS` when the serial is unknown.
    pub fn id(&self) -> String {
        match &self.serial {
            Some(s) => format!("cameo:{s}"),
            None => format!("cameo:{}-{}", self.bus, self.address),
        }
    }
}

fn is_silhouette_vendor(vendor: u16) -> bool {
    vendor == VENDOR_GRAPHTEC || vendor == VENDOR_SILHOUETTE
}

fn context() -> Result<rusb::Context, LinkError> {
    rusb::Context::new().map_err(|e| {
        LinkError::Io(format!("USB is not usable here (libusb: {e}); on Linux it needs /dev/bus/usb (in a container, pass it in)"))
    })
}

/// Every Silhouette (or other Graphtec device) on the USB buses.
pub fn list_cutters() -> Result<Vec<FoundCutter>, LinkError> {
    let ctx = context()?;
    let devices = ctx
        .devices()
        .map_err(|e| LinkError::Io(format!("cannot list USB devices: {e}")))?;
    let mut out = Vec::new();
    for dev in devices.iter() {
        let Ok(desc) = dev.device_descriptor() else {
            continue;
        };
        if !is_silhouette_vendor(desc.vendor_id()) {
            continue;
        }
        let (serial, problem) = match dev.open() {
            Ok(h) => (h.read_serial_number_string_ascii(&desc).ok(), None),
            Err(rusb::Error::Access) => (None, Some(permission_hint())),
            Err(e) => (None, Some(format!("cannot open: {e}"))),
        };
        out.push(FoundCutter {
            vendor: desc.vendor_id(),
            product: desc.product_id(),
            model: model::by_usb_id(desc.vendor_id(), desc.product_id()),
            serial,
            bus: dev.bus_number(),
            address: dev.address(),
            problem,
        });
    }
    out.sort_by_key(|c| (c.bus, c.address));
    Ok(out)
}

/// Opens a Silhouette: the one whose serial (or `BUS-ADDRESS`) is `which`, or the only/first one when `None`.
/// Returns the link (interface 0 claimed) and the model its product id names, if known.
pub fn open_cutter(
    which: Option<&str>,
) -> Result<(UsbLink<RusbDevice>, Option<&'static Model>), LinkError> {
    let ctx = context()?;
    let devices = ctx
        .devices()
        .map_err(|e| LinkError::Io(format!("cannot list USB devices: {e}")))?;
    let mut seen = Vec::new();
    for dev in devices.iter() {
        let Ok(desc) = dev.device_descriptor() else {
            continue;
        };
        if !is_silhouette_vendor(desc.vendor_id()) {
            continue;
        }
        let place = format!("{}-{}", dev.bus_number(), dev.address());
        let handle = match dev.open() {
            Ok(h) => h,
            Err(rusb::Error::Access) => return Err(LinkError::Permission(permission_hint())),
            Err(e) => {
                return Err(LinkError::Io(format!(
                    "cannot open the cutter at USB {place}: {e}"
                )))
            }
        };
        let serial = handle.read_serial_number_string_ascii(&desc).ok();
        if let Some(w) = which {
            if serial.as_deref() != Some(w) && place != w {
                seen.push(serial.unwrap_or(place));
                continue;
            }
        }
        let mut bulk_endpoints = Vec::new();
        let mut interface0 = (0, 0, 0);
        if let Ok(cfg) = dev
            .active_config_descriptor()
            .or_else(|_| dev.config_descriptor(0))
        {
            for iface in cfg.interfaces().filter(|i| i.number() == 0) {
                for alt in iface.descriptors() {
                    interface0 = (alt.class_code(), alt.sub_class_code(), alt.protocol_code());
                    for ep in alt.endpoint_descriptors() {
                        if ep.transfer_type() == rusb::TransferType::Bulk {
                            bulk_endpoints.push(ep.address());
                        }
                    }
                }
            }
        }
        let descriptor = UsbDescriptor {
            vendor: desc.vendor_id(),
            product: desc.product_id(),
            serial,
            interface0,
            bulk_endpoints,
        };
        let model = model::by_usb_id(descriptor.vendor, descriptor.product);
        let link = UsbLink::open(RusbDevice { handle, descriptor })?;
        return Ok((link, model));
    }
    Err(LinkError::Disconnected(match which {
        Some(w) if !seen.is_empty() => format!(
            "no Silhouette cutter with serial {w} (found: {})",
            seen.join(", ")
        ),
        Some(w) => format!("no Silhouette cutter with serial {w} is connected"),
        None => "no Silhouette cutter is connected (USB vendor 0b4d or 3844)".into(),
    }))
}

/// A [`crate::gpgl::GpglCutter`] for a Silhouette on USB: the one with serial (or `BUS-ADDRESS`) `which`, or
/// the first one found. Opens it once to learn its model (product id, then `FG`), then opens a new session
/// for every job.
pub fn cameo_cutter(
    which: Option<&str>,
    options: crate::gpgl::GpglOptions,
) -> Result<crate::gpgl::GpglCutter<UsbLink<RusbDevice>>, crate::CutError> {
    let (link, by_product) = open_cutter(which)?;
    let serial = link.descriptor().serial;
    let d = link.descriptor();
    let pid_model = by_product;
    let session =
        crate::gpgl::Session::start(link, pid_model, options.clone()).map_err(|e| {
            match (e, pid_model) {
                (crate::CutError::Protocol(m), None) => crate::CutError::Protocol(format!(
                    "USB device {:04x}:{:04x} is not in FoldMold's model table and {m}",
                    d.vendor, d.product
                )),
                (e, _) => e,
            }
        })?;
    let model = session.model;
    drop(session);
    let key = serial.clone().or_else(|| which.map(str::to_string));
    let id = format!("cameo:{}", key.clone().unwrap_or_else(|| "usb".into()));
    let open: crate::gpgl::Opener<UsbLink<RusbDevice>> =
        Box::new(move || open_cutter(key.as_deref()));
    Ok(crate::gpgl::GpglCutter::new(id, model, open, options))
}
