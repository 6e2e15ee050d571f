//! One CAN frame as the host sees it, whatever the source (box log or any CAN log file).
//!
//! [`HostFrame`] carries what a classic log frame ([`mb_log::CanFrame`]) cannot: CAN FD
//! (up to 64 bytes, BRS/ESI), the interface it was seen on, and an unknown direction. A box
//! log's frame converts without loss (`HostFrame::from(&log_frame)`); a classic host frame
//! converts back (`mb_log::CanFrame::try_from(&host_frame)`, the frame `mb-host replay`
//! sends).

pub use mb_log::Direction;

/// Linux IFNAMSIZ is 16 including the terminating NUL.
const INTERFACE_CAP: usize = 15;

/// A network interface name (`can0`) stored inline so frames need no allocation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct Interface {
    bytes: [u8; INTERFACE_CAP],
    len: u8,
}

impl Interface {
    pub fn new(name: &str) -> Option<Self> {
        let mut bytes = [0u8; INTERFACE_CAP];
        bytes
            .get_mut(..name.len())?
            .copy_from_slice(name.as_bytes());
        Some(Self {
            bytes,
            len: name.len() as u8,
        })
    }

    pub fn as_str(&self) -> &str {
        let raw = self.bytes.get(..self.len as usize).unwrap_or_default();
        std::str::from_utf8(raw).unwrap_or_default()
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// A CAN frame from any source the host reads (box log, candump; classic or FD).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HostFrame {
    /// 11- or 29-bit identifier (flags stripped).
    pub id: u32,
    pub extended: bool,
    pub rtr: bool,
    /// An error frame (the id then holds the error class bits).
    pub error: bool,
    pub fd: bool,
    /// CAN FD bit-rate switch / error state indicator.
    pub brs: bool,
    pub esi: bool,
    /// Payload length in bytes (0..=8 classic, up to 64 FD). For RTR, the requested length.
    pub len: u8,
    /// Raw DLC 9..15 of a classic frame carrying 8 bytes (`len8_dlc`), if the source kept it.
    pub raw_dlc: Option<u8>,
    pub data: [u8; 64],
    /// Which way the frame went, when the source knows.
    pub direction: Option<Direction>,
    /// Empty when the source has one bus only (the measurement box).
    pub interface: Interface,
}

impl Default for HostFrame {
    fn default() -> Self {
        Self {
            id: 0,
            extended: false,
            rtr: false,
            error: false,
            fd: false,
            brs: false,
            esi: false,
            len: 0,
            raw_dlc: None,
            data: [0; 64],
            direction: None,
            interface: Interface::default(),
        }
    }
}

impl HostFrame {
    /// A classic data frame.
    pub fn classic(id: u32, extended: bool, payload: &[u8]) -> Self {
        let mut frame = Self {
            id,
            extended,
            ..Self::default()
        };
        let len = payload.len().min(8);
        if let (Some(dst), Some(src)) = (frame.data.get_mut(..len), payload.get(..len)) {
            dst.copy_from_slice(src);
        }
        frame.len = len as u8;
        frame
    }

    /// The data bytes (empty for remote frames).
    pub fn payload(&self) -> &[u8] {
        if self.rtr {
            return &[];
        }
        self.data.get(..self.len as usize).unwrap_or_default()
    }

    /// The DLC field as sent on the wire.
    pub fn dlc(&self) -> u8 {
        if let Some(raw) = self.raw_dlc {
            return raw;
        }
        match self.len {
            0..=8 => self.len,
            9..=12 => 9,
            13..=16 => 10,
            17..=20 => 11,
            21..=24 => 12,
            25..=32 => 13,
            33..=48 => 14,
            _ => 15,
        }
    }

    /// Payload length of a DLC code (CAN FD's table; a classic frame's 9..15 mean 8 bytes).
    pub fn fd_len_of_dlc(dlc: u8) -> u8 {
        match dlc {
            0..=8 => dlc,
            9 => 12,
            10 => 16,
            11 => 20,
            12 => 24,
            13 => 32,
            14 => 48,
            _ => 64,
        }
    }

    pub fn is_valid_fd_len(len: usize) -> bool {
        matches!(len, 0..=8 | 12 | 16 | 20 | 24 | 32 | 48 | 64)
    }

    pub fn interface_or<'a>(&'a self, default: &'a str) -> &'a str {
        if self.interface.is_empty() {
            default
        } else {
            self.interface.as_str()
        }
    }
}

impl From<&mb_log::CanFrame> for HostFrame {
    /// A box log's frame: classic, direction known, no interface (the box has one bus).
    fn from(c: &mb_log::CanFrame) -> Self {
        let mut frame = HostFrame::classic(c.id, c.extended, c.data());
        frame.rtr = c.rtr;
        frame.error = c.error;
        if c.rtr {
            frame.len = c.dlc.min(8);
        }
        if c.dlc > 8 {
            frame.raw_dlc = Some(c.dlc);
        }
        frame.direction = Some(c.direction);
        frame
    }
}

/// A CAN FD frame (or one longer than 8 bytes) has no classic log frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NotClassic;

impl TryFrom<&HostFrame> for mb_log::CanFrame {
    type Error = NotClassic;

    /// The classic frame (id, flags, wire DLC, data; an unknown direction becomes `Rx`). The
    /// interface is not part of a log frame and is dropped.
    fn try_from(f: &HostFrame) -> Result<Self, NotClassic> {
        if f.fd || f.len > 8 {
            return Err(NotClassic);
        }
        let mut data = [0u8; 8];
        let payload = f.payload();
        data[..payload.len()].copy_from_slice(payload);
        Ok(mb_log::CanFrame {
            id: f.id,
            extended: f.extended,
            rtr: f.rtr,
            error: f.error,
            direction: f.direction.unwrap_or_default(),
            dlc: f.dlc(),
            data,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_frames_round_trip_through_host_frames() {
        let log = [
            mb_log::CanFrame::new(0x123, false, &[1, 2, 3], Direction::Tx).unwrap(),
            mb_log::CanFrame::new(0x18FF_0001, true, &[9; 8], Direction::Rx).unwrap(),
            mb_log::CanFrame {
                rtr: true,
                dlc: 4,
                ..mb_log::CanFrame::new(0x7FF, false, &[], Direction::Rx).unwrap()
            },
            mb_log::CanFrame {
                dlc: 15,
                ..mb_log::CanFrame::new(0x100, false, &[0xAA; 8], Direction::Rx).unwrap()
            },
            mb_log::CanFrame {
                error: true,
                ..mb_log::CanFrame::new(0x44, false, &[0, 0x10, 0, 0, 0, 0, 0x80, 0], Direction::Rx)
                    .unwrap()
            },
        ];
        for c in log {
            let host = HostFrame::from(&c);
            assert_eq!(host.direction, Some(c.direction));
            assert_eq!(mb_log::CanFrame::try_from(&host), Ok(c));
        }
        let fd = HostFrame {
            fd: true,
            len: 12,
            ..HostFrame::default()
        };
        assert_eq!(mb_log::CanFrame::try_from(&fd), Err(NotClassic));
    }
}
