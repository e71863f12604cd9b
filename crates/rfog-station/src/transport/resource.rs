//! Instrument addresses: VISA resource strings, device paths and `host:port`, and the line
//! settings of serial ports.

use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::vxi11::{CorePort, PORTMAPPER_PORT};
use crate::error::StationError;

/// What this station can reach, for error messages.
pub const SUPPORTED: &str =
    "TCPIP[n]::HOST::PORT::SOCKET, TCPIP[n]::HOST[::inst0]::INSTR (VXI-11), \
     USB[n]::VID::PID::SERIAL[::INTF]::INSTR or /dev/usbtmcN (Linux usbtmc driver), \
     ASRL/dev/ttyUSB0::INSTR or a serial device path, or HOST:PORT";

/// Where an instrument is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Resource {
    /// A raw TCP socket (`TCPIP::HOST::PORT::SOCKET`, `HOST:PORT`).
    Socket {
        /// Host name or address.
        host: String,
        /// TCP port (5025 Keysight/Siglent, 5555 Rigol).
        port: u16,
    },
    /// A VXI-11 device (`TCPIP::HOST[::inst0]::INSTR`).
    Vxi11 {
        /// Host name or address.
        host: String,
        /// The device name (`inst0`).
        device: String,
        /// Portmapper (port 111) or a core channel port given as `HOST,PORT`.
        port: CorePort,
    },
    /// A USBTMC device through the Linux usbtmc driver.
    Usbtmc {
        /// `/dev/usbtmcN` given directly, or found from the USB identifiers.
        path: Option<PathBuf>,
        /// USB vendor id, product id and serial number (`USB::0x0957::0x2807::MY123::INSTR`).
        usb: Option<(u16, u16, String)>,
    },
    /// A serial port (`ASRL/dev/ttyUSB0::INSTR`, `/dev/ttyUSB0`).
    Serial {
        /// Device path.
        path: String,
    },
}

fn unsupported(text: &str, why: &str) -> StationError {
    StationError::Resource {
        resource: text.to_owned(),
        message: format!("{why}; supported: {SUPPORTED}"),
    }
}

fn usb_id(text: &str) -> Option<u16> {
    let t = text.trim();
    match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        Some(hex) => u16::from_str_radix(hex, 16).ok(),
        None => t.parse().ok(),
    }
}

impl FromStr for Resource {
    type Err = StationError;

    fn from_str(text: &str) -> Result<Self, StationError> {
        let t = text.trim();
        let parts: Vec<&str> = t.split("::").collect();
        let head = parts[0].to_ascii_uppercase();
        let board = |prefix: &str| {
            head.strip_prefix(prefix)
                .is_some_and(|n| n.chars().all(|c| c.is_ascii_digit()))
        };
        let class = parts
            .last()
            .map(|s| s.to_ascii_uppercase())
            .unwrap_or_default();
        if parts.len() > 1 && board("TCPIP") {
            let host = parts[1];
            return match (parts.len(), class.as_str()) {
                (4, "SOCKET") => {
                    let port = parts[2].parse().map_err(|_| {
                        unsupported(text, &format!("`{}` is not a port number", parts[2]))
                    })?;
                    Ok(Resource::Socket {
                        host: host.to_owned(),
                        port,
                    })
                }
                (3 | 4, "INSTR") => {
                    let device = if parts.len() == 4 { parts[2] } else { "inst0" };
                    if device.to_ascii_lowercase().starts_with("hislip") {
                        return Err(unsupported(text, "HiSLIP is not supported"));
                    }
                    // pyvisa-py's `HOST,PORT`: the core channel's port, no portmapper.
                    let (host, port) = match host.split_once(',') {
                        Some((h, p)) => {
                            let p = p.parse().map_err(|_| {
                                unsupported(text, &format!("`{p}` is not a port number"))
                            })?;
                            (h, CorePort::Direct(p))
                        }
                        None => (host, CorePort::Portmapper(PORTMAPPER_PORT)),
                    };
                    Ok(Resource::Vxi11 {
                        host: host.to_owned(),
                        device: device.to_owned(),
                        port,
                    })
                }
                _ => Err(unsupported(text, "not a TCPIP SOCKET or INSTR resource")),
            };
        }
        if parts.len() > 1 && board("USB") {
            if class != "INSTR" || !(5..=6).contains(&parts.len()) {
                return Err(unsupported(
                    text,
                    "only USBTMC INSTR resources are supported",
                ));
            }
            let (vid, pid) = match (usb_id(parts[1]), usb_id(parts[2])) {
                (Some(v), Some(p)) => (v, p),
                _ => return Err(unsupported(text, "vendor and product ids must be numbers")),
            };
            return Ok(Resource::Usbtmc {
                path: None,
                usb: Some((vid, pid, parts[3].to_owned())),
            });
        }
        if head.starts_with("ASRL") {
            let path = &parts[0][4..];
            if class != "INSTR" || parts.len() != 2 || !path.starts_with('/') {
                return Err(unsupported(
                    text,
                    "serial resources are ASRL<device path>::INSTR (ASRL/dev/ttyUSB0::INSTR)",
                ));
            }
            return Ok(Resource::Serial {
                path: path.to_owned(),
            });
        }
        for (prefix, name) in [
            ("GPIB", "GPIB"),
            ("VXI", "VXI"),
            ("PXI", "PXI"),
            ("FIREWIRE", "FireWire"),
        ] {
            if head.starts_with(prefix) {
                return Err(unsupported(text, &format!("{name} is not supported")));
            }
        }
        // The usbtmc driver's nodes (or a link named like one, e.g. to a stand-in pty).
        let file_name = std::path::Path::new(t).file_name().and_then(|n| n.to_str());
        if t.starts_with('/') && file_name.is_some_and(|n| n.starts_with("usbtmc")) {
            return Ok(Resource::Usbtmc {
                path: Some(PathBuf::from(t)),
                usb: None,
            });
        }
        if t.starts_with('/') {
            return Ok(Resource::Serial { path: t.to_owned() });
        }
        if let Some((host, port)) = t.rsplit_once(':') {
            if let Ok(port) = port.parse() {
                let host = host.trim_start_matches('[').trim_end_matches(']');
                if !host.is_empty() {
                    return Ok(Resource::Socket {
                        host: host.to_owned(),
                        port,
                    });
                }
            }
        }
        Err(unsupported(text, "not an instrument address"))
    }
}

impl Resource {
    /// The usbtmc device node: the path given, or the `/dev/usbtmcN` whose USB device has the
    /// resource's vendor, product and serial (from sysfs).
    pub fn usbtmc_path(&self) -> Result<PathBuf, StationError> {
        match self {
            Resource::Usbtmc { path: Some(p), .. } => Ok(p.clone()),
            Resource::Usbtmc {
                usb: Some((vid, pid, serial)),
                ..
            } => find_usbtmc(
                std::path::Path::new("/sys/class/usbmisc"),
                *vid,
                *pid,
                serial,
            )
            .ok_or_else(|| StationError::Resource {
                resource: format!("USB::{vid:#06x}::{pid:#06x}::{serial}::INSTR"),
                message: "no usbtmc device with this vendor, product and serial: is it \
                              plugged in and the usbtmc kernel module loaded (modprobe usbtmc)?"
                    .into(),
            }),
            other => Err(StationError::Resource {
                resource: format!("{other:?}"),
                message: "not a USBTMC resource".into(),
            }),
        }
    }
}

/// Looks through `class_dir` (`/sys/class/usbmisc`) for a usbtmc node whose USB device (the
/// interface's parent in sysfs) has these ids.
fn find_usbtmc(class_dir: &std::path::Path, vid: u16, pid: u16, serial: &str) -> Option<PathBuf> {
    let read = |p: PathBuf| std::fs::read_to_string(p).ok().map(|s| s.trim().to_owned());
    for entry in std::fs::read_dir(class_dir).ok()?.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if !name.starts_with("usbtmc") {
            continue;
        }
        let usb_device = entry.path().join("device").join("..");
        let id = |f: &str| read(usb_device.join(f)).and_then(|s| u16::from_str_radix(&s, 16).ok());
        if id("idVendor") == Some(vid)
            && id("idProduct") == Some(pid)
            && read(usb_device.join("serial")).as_deref() == Some(serial)
        {
            return Some(PathBuf::from("/dev").join(name));
        }
    }
    None
}

/// Parity of a serial line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Parity {
    /// No parity bit.
    #[default]
    None,
    /// Odd parity.
    Odd,
    /// Even parity.
    Even,
}

/// Flow control of a serial line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlowControl {
    /// None.
    #[default]
    None,
    /// XON/XOFF.
    Software,
    /// RTS/CTS.
    Hardware,
}

/// The line settings of an RS-232 instrument (the front panel's or the manual's).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SerialSettings {
    /// Baud rate.
    #[serde(default = "default_baud")]
    pub baud_rate: u32,
    /// Data bits, 5..=8.
    #[serde(default = "default_data_bits")]
    pub data_bits: u8,
    /// Parity.
    #[serde(default)]
    pub parity: Parity,
    /// Stop bits, 1 or 2.
    #[serde(default = "default_stop_bits")]
    pub stop_bits: u8,
    /// Flow control.
    #[serde(default)]
    pub flow_control: FlowControl,
}

fn default_baud() -> u32 {
    9600
}
pub(crate) fn default_data_bits() -> u8 {
    8
}
pub(crate) fn default_stop_bits() -> u8 {
    1
}

impl Default for SerialSettings {
    fn default() -> Self {
        Self {
            baud_rate: default_baud(),
            data_bits: default_data_bits(),
            parity: Parity::None,
            stop_bits: default_stop_bits(),
            flow_control: FlowControl::None,
        }
    }
}

impl SerialSettings {
    /// Checks the values against what a UART can do.
    pub fn validate(&self) -> Result<(), String> {
        if self.baud_rate == 0 {
            return Err("baud_rate must be positive".into());
        }
        if !(5..=8).contains(&self.data_bits) {
            return Err(format!("data_bits = {}: must be 5..=8", self.data_bits));
        }
        if !(1..=2).contains(&self.stop_bits) {
            return Err(format!("stop_bits = {}: must be 1 or 2", self.stop_bits));
        }
        Ok(())
    }

    /// A `serialport` builder for `path` with these settings.
    pub fn builder(&self, path: &str, timeout: Duration) -> serialport::SerialPortBuilder {
        use serialport::{DataBits, StopBits};
        let data_bits = match self.data_bits {
            5 => DataBits::Five,
            6 => DataBits::Six,
            7 => DataBits::Seven,
            _ => DataBits::Eight,
        };
        serialport::new(path, self.baud_rate)
            .data_bits(data_bits)
            .parity(match self.parity {
                Parity::None => serialport::Parity::None,
                Parity::Odd => serialport::Parity::Odd,
                Parity::Even => serialport::Parity::Even,
            })
            .stop_bits(if self.stop_bits == 2 {
                StopBits::Two
            } else {
                StopBits::One
            })
            .flow_control(match self.flow_control {
                FlowControl::None => serialport::FlowControl::None,
                FlowControl::Software => serialport::FlowControl::Software,
                FlowControl::Hardware => serialport::FlowControl::Hardware,
            })
            .timeout(timeout)
    }
}

/// How lines are framed on an instrument link, and the serial settings if it is a serial port.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LineSettings {
    /// Line terminator: `"\n"` (default), `"\r\n"` or `"\r"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub terminator: Option<String>,
    /// Serial line settings (serial ports only).
    #[serde(default)]
    pub serial: SerialSettings,
}

impl LineSettings {
    /// The terminator written after each command and expected after each answer.
    pub fn terminator(&self) -> &str {
        self.terminator.as_deref().unwrap_or("\n")
    }

    /// Checks the terminator and the serial settings.
    pub fn validate(&self) -> Result<(), String> {
        if !matches!(self.terminator(), "\n" | "\r\n" | "\r") {
            return Err(format!(
                "terminator {:?}: must be \"\\n\", \"\\r\\n\" or \"\\r\"",
                self.terminator()
            ));
        }
        self.serial.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(t: &str) -> Resource {
        t.parse().unwrap_or_else(|e| panic!("{t}: {e}"))
    }

    #[test]
    fn resource_strings_as_users_write_them() {
        let socket = |host: &str, port| Resource::Socket {
            host: host.into(),
            port,
        };
        assert_eq!(
            parse("TCPIP0::192.168.1.5::5025::SOCKET"),
            socket("192.168.1.5", 5025)
        );
        assert_eq!(
            parse("tcpip::rigol.lab::5555::socket"),
            socket("rigol.lab", 5555)
        );
        assert_eq!(parse("192.168.1.5:5025"), socket("192.168.1.5", 5025));
        assert_eq!(parse("[::1]:5025"), socket("::1", 5025));
        let vxi = |host: &str, device: &str, port| Resource::Vxi11 {
            host: host.into(),
            device: device.into(),
            port,
        };
        assert_eq!(
            parse("TCPIP::10.0.0.7::INSTR"),
            vxi("10.0.0.7", "inst0", CorePort::Portmapper(111))
        );
        assert_eq!(
            parse("TCPIP1::10.0.0.7::inst1::INSTR"),
            vxi("10.0.0.7", "inst1", CorePort::Portmapper(111))
        );
        assert_eq!(
            parse("TCPIP::127.0.0.1,40123::inst0::INSTR"),
            vxi("127.0.0.1", "inst0", CorePort::Direct(40123))
        );
        assert_eq!(
            parse("USB0::0x0957::0x2807::MY12345678::0::INSTR"),
            Resource::Usbtmc {
                path: None,
                usb: Some((0x0957, 0x2807, "MY12345678".into()))
            }
        );
        assert_eq!(
            parse("/dev/usbtmc0"),
            Resource::Usbtmc {
                path: Some("/dev/usbtmc0".into()),
                usb: None
            }
        );
        assert_eq!(
            parse("ASRL/dev/ttyUSB0::INSTR"),
            Resource::Serial {
                path: "/dev/ttyUSB0".into()
            }
        );
        assert_eq!(
            parse("/dev/ttyS1"),
            Resource::Serial {
                path: "/dev/ttyS1".into()
            }
        );
    }

    #[test]
    fn unsupported_resources_name_what_is_supported() {
        for (text, why) in [
            ("TCPIP::10.0.0.7::hislip0::INSTR", "HiSLIP is not supported"),
            ("GPIB0::10::INSTR", "GPIB is not supported"),
            ("USB0::0x0957::0x2807::MY1::RAW", "only USBTMC INSTR"),
            ("TCPIP::host::notaport::SOCKET", "not a port number"),
            ("ASRL3::INSTR", "ASRL<device path>::INSTR"),
            ("just-a-name", "not an instrument address"),
        ] {
            let e = text.parse::<Resource>().unwrap_err().to_string();
            assert!(e.contains(why), "{text}: {e}");
            assert!(e.contains("TCPIP[n]::HOST::PORT::SOCKET"), "{text}: {e}");
        }
    }

    #[test]
    fn usbtmc_is_found_by_its_usb_ids_in_sysfs() {
        // A sysfs layout as the kernel makes it: usbmisc/usbtmc3/device -> the interface, whose
        // parent is the USB device with idVendor, idProduct and serial.
        let root = std::env::temp_dir().join(format!("rfog-sysfs-{}", std::process::id()));
        let device = root.join("devices/usb1/1-2");
        let interface = device.join("1-2:1.0");
        std::fs::create_dir_all(&interface).unwrap();
        std::fs::write(device.join("idVendor"), "0957\n").unwrap();
        std::fs::write(device.join("idProduct"), "2807\n").unwrap();
        std::fs::write(device.join("serial"), "MY12345678\n").unwrap();
        let class = root.join("class/usbmisc/usbtmc3");
        std::fs::create_dir_all(&class).unwrap();
        std::os::unix::fs::symlink(&interface, class.join("device")).unwrap();
        let classes = root.join("class/usbmisc");
        assert_eq!(
            find_usbtmc(&classes, 0x0957, 0x2807, "MY12345678"),
            Some(PathBuf::from("/dev/usbtmc3"))
        );
        assert_eq!(find_usbtmc(&classes, 0x0957, 0x2807, "OTHER"), None);
        std::fs::remove_dir_all(&root).unwrap();
    }
}
