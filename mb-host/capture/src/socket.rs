//! The SocketCAN side: interface checks, a receive socket with kernel timestamps and the
//! kernel's drop counter, and `struct can_frame` bytes to and from the log's [`CanFrame`].

use std::io;
use std::io::IoSliceMut;
use std::os::fd::AsRawFd;
use std::path::Path;
use std::time::Duration;

use mb_log::{CanFrame, Direction};
use nix::sys::socket::{recvmsg, setsockopt, sockopt, ControlMessageOwned, MsgFlags};
use socketcan::{CanFilter, CanSocket, Socket, SocketOptions};

/// `struct can_frame` is 16 bytes: can_id (u32, host order), len, pad, res0, len8_dlc, `data[8]`.
pub const CAN_MTU: usize = 16;
pub const CAN_EFF_FLAG: u32 = 0x8000_0000;
pub const CAN_RTR_FLAG: u32 = 0x4000_0000;
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;
pub const CAN_EFF_MASK: u32 = 0x1FFF_FFFF;
pub const CAN_SFF_MASK: u32 = 0x7FF;
const ARPHRD_CAN: u32 = 280;
const IFF_UP: u32 = 0x1;

/// A classic frame from SocketCAN's `can_id` word (EFF/RTR/ERR flags in the top bits), the
/// wire DLC (0..=15; 9..=15 only when the controller reports `len8_dlc`) and the data bytes,
/// as received (`Direction::Rx`). Data bytes beyond the DLC are zeroed; an error frame keeps
/// its class bits as the id (bits above 0x7FF only fit the 29-bit field, so it is then marked
/// extended).
pub fn frame(can_id: u32, dlc: u8, data: [u8; 8]) -> CanFrame {
    let error = can_id & CAN_ERR_FLAG != 0;
    let eff = can_id & CAN_EFF_FLAG != 0;
    let id = if eff || error {
        can_id & CAN_EFF_MASK
    } else {
        can_id & CAN_SFF_MASK
    };
    let mut frame = CanFrame {
        id,
        extended: eff || (error && id > CAN_SFF_MASK),
        rtr: can_id & CAN_RTR_FLAG != 0,
        error,
        direction: Direction::Rx,
        dlc: dlc.min(15),
        data: [0; 8],
    };
    let n = frame.data_len();
    frame.data[..n].copy_from_slice(&data[..n]);
    frame
}

/// Parse `struct can_frame` bytes; None if shorter than [`CAN_MTU`] or the length is above 8
/// (a CAN FD frame).
pub fn parse(bytes: &[u8]) -> Option<CanFrame> {
    let b: &[u8; CAN_MTU] = bytes.get(..CAN_MTU)?.try_into().ok()?;
    let can_id = u32::from_ne_bytes([b[0], b[1], b[2], b[3]]);
    let len = b[4];
    if len > 8 {
        return None;
    }
    let len8_dlc = b[7];
    let dlc = if len == 8 && (9..=15).contains(&len8_dlc) {
        len8_dlc
    } else {
        len
    };
    let mut data = [0u8; 8];
    data.copy_from_slice(&b[8..16]);
    Some(frame(can_id, dlc, data))
}

/// `struct can_frame` bytes of a frame to send (unused data bytes zeroed; the direction is
/// not part of the wire frame).
pub fn to_bytes(frame: &CanFrame) -> [u8; CAN_MTU] {
    let mut b = [0u8; CAN_MTU];
    b[..4].copy_from_slice(&frame.id_word().to_ne_bytes());
    b[4] = frame.dlc.min(8);
    if frame.dlc > 8 {
        b[7] = frame.dlc;
    }
    let data = frame.data();
    b[8..8 + data.len()].copy_from_slice(data);
    b
}

/// What `/sys/class/net/<iface>` says about an interface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IfaceState {
    Missing,
    NotCan,
    Down,
    Up,
}

/// Interface state from sysfs (no socket needed).
pub fn iface_state(iface: &str) -> IfaceState {
    if iface.is_empty() || iface.contains('/') {
        return IfaceState::Missing;
    }
    let dir = Path::new("/sys/class/net").join(iface);
    let read_hex = |name: &str| -> Option<u32> {
        let text = std::fs::read_to_string(dir.join(name)).ok()?;
        let t = text.trim();
        let t = t.strip_prefix("0x").unwrap_or(t);
        u32::from_str_radix(t, 16).ok()
    };
    let Ok(kind) = std::fs::read_to_string(dir.join("type")) else {
        return IfaceState::Missing;
    };
    if kind.trim().parse::<u32>().ok() != Some(ARPHRD_CAN) {
        return IfaceState::NotCan;
    }
    match read_hex("flags") {
        Some(flags) if flags & IFF_UP != 0 => IfaceState::Up,
        _ => IfaceState::Down,
    }
}

/// The documented start-up errors (`mb-host capture` / `replay` exit with code 2).
pub fn iface_error(iface: &str, state: IfaceState) -> Option<String> {
    match state {
        IfaceState::Up => None,
        IfaceState::Missing => Some(format!(
            "CAN interface `{iface}` not found (no /sys/class/net/{iface}): plug in the adapter \
             and check `ip link`; set it up with `ip link set {iface} up type can bitrate 500000`"
        )),
        IfaceState::NotCan => Some(format!(
            "interface `{iface}` is not a CAN interface (type is not ARPHRD_CAN)"
        )),
        IfaceState::Down => Some(format!(
            "CAN interface `{iface}` is down: `ip link set {iface} up type can bitrate 500000`"
        )),
    }
}

/// Which receive timestamps to ask the kernel for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TimestampMode {
    /// Hardware timestamps where the adapter has them, else kernel software timestamps.
    Auto,
    /// Require adapter hardware timestamps.
    Hardware,
    /// Kernel software receive timestamps (`SO_TIMESTAMPNS`).
    Software,
}

/// One received frame with its timestamps and the socket's drop counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    pub frame: CanFrame,
    /// Kernel software receive time, realtime ns.
    pub software_ns: Option<i128>,
    /// Adapter hardware time, ns in the adapter's clock.
    pub hardware_ns: Option<u64>,
    /// `SO_RXQ_OVFL`: frames the kernel dropped on this socket so far (0 when not reported).
    pub kernel_drops: u32,
}

#[repr(C, align(8))]
struct CmsgBuffer([u8; 256]);

/// A raw CAN socket set up for capture.
pub struct Receiver {
    socket: CanSocket,
    hardware: bool,
    cmsg: CmsgBuffer,
}

impl Receiver {
    /// Open and configure. `filters` empty = every frame; error frames are always received.
    pub fn open(
        iface: &str,
        filters: &[(u32, u32)],
        mode: TimestampMode,
        rcvbuf: usize,
        timeout: Duration,
    ) -> io::Result<Self> {
        let socket = CanSocket::open(iface)?;
        if !filters.is_empty() {
            let f: Vec<CanFilter> = filters
                .iter()
                .map(|&(id, mask)| CanFilter::new(id, mask))
                .collect();
            socket.set_filters(&f)?;
        }
        socket.set_error_filter_accept_all()?;
        setsockopt(&socket, sockopt::RxqOvfl, &1)?;
        // A large receive queue rides out disk stalls; FORCE needs CAP_NET_ADMIN, the plain
        // option is capped at net.core.rmem_max.
        if setsockopt(&socket, sockopt::RcvBufForce, &rcvbuf).is_err() {
            let _ = setsockopt(&socket, sockopt::RcvBuf, &rcvbuf);
        }
        let hardware = match mode {
            TimestampMode::Software => false,
            TimestampMode::Auto => socket.has_hw_timestamps(),
            TimestampMode::Hardware => {
                if !socket.has_hw_timestamps() {
                    return Err(io::Error::new(
                        io::ErrorKind::Unsupported,
                        format!("`{iface}` has no hardware receive timestamps (use --timestamps software)"),
                    ));
                }
                true
            }
        };
        socket.set_recv_timestamp(true)?;
        if hardware {
            use socketcan::timestamp::*;
            socket.set_timestamping(
                SOF_TIMESTAMPING_RX_HARDWARE
                    | SOF_TIMESTAMPING_RAW_HARDWARE
                    | SOF_TIMESTAMPING_RX_SOFTWARE
                    | SOF_TIMESTAMPING_SOFTWARE
                    | SOF_TIMESTAMPING_OPT_CMSG,
            )?;
        }
        socket.set_read_timeout(timeout)?;
        Ok(Self {
            socket,
            hardware,
            cmsg: CmsgBuffer([0; 256]),
        })
    }

    pub fn hardware_timestamps(&self) -> bool {
        self.hardware
    }

    /// The receive queue size the kernel granted (bytes).
    pub fn rcvbuf(&self) -> usize {
        nix::sys::socket::getsockopt(&self.socket, sockopt::RcvBuf).unwrap_or(0)
    }

    /// Block until a frame arrives or the timeout passes (`Ok(None)`). No allocation.
    pub fn recv(&mut self) -> io::Result<Option<Received>> {
        let mut buf = [0u8; CAN_MTU];
        let fd = self.socket.as_raw_fd();
        let mut iov = [IoSliceMut::new(&mut buf)];
        let msg = match recvmsg::<()>(fd, &mut iov, Some(&mut self.cmsg.0), MsgFlags::empty()) {
            Ok(m) => m,
            Err(nix::errno::Errno::EAGAIN | nix::errno::Errno::EINTR) => return Ok(None),
            Err(e) => return Err(io::Error::from(e)),
        };
        let bytes = msg.bytes;
        let mut software_ns = None;
        let mut hardware_ns = None;
        let mut kernel_drops = 0;
        if let Ok(cmsgs) = msg.cmsgs() {
            for c in cmsgs {
                match c {
                    ControlMessageOwned::ScmTimestampns(ts) => {
                        software_ns = Some(
                            i128::from(ts.tv_sec()) * 1_000_000_000 + i128::from(ts.tv_nsec()),
                        );
                    }
                    ControlMessageOwned::ScmTimestampsns(ts) => {
                        let hw = i128::from(ts.hw_raw.tv_sec()) * 1_000_000_000
                            + i128::from(ts.hw_raw.tv_nsec());
                        if hw > 0 {
                            hardware_ns = u64::try_from(hw).ok();
                        }
                    }
                    ControlMessageOwned::RxqOvfl(n) => kernel_drops = n,
                    _ => {}
                }
            }
        }
        let _ = iov;
        match parse(buf.get(..bytes).unwrap_or(&[])) {
            Some(frame) => Ok(Some(Received {
                frame,
                software_ns,
                hardware_ns,
                kernel_drops,
            })),
            None => Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("received {bytes} bytes, not a classic CAN frame"),
            )),
        }
    }
}

/// A raw CAN socket for sending.
pub struct Sender {
    socket: CanSocket,
}

impl Sender {
    pub fn open(iface: &str) -> io::Result<Self> {
        let socket = CanSocket::open(iface)?;
        // Sending only: receive nothing.
        socket.set_filter_drop_all()?;
        Ok(Self { socket })
    }

    /// Send one frame; `ENOBUFS` (transmit queue full) is retried after a short pause, up to
    /// `patience`.
    pub fn send(&self, frame: &CanFrame, patience: Duration) -> io::Result<()> {
        let bytes = to_bytes(frame);
        let started = std::time::Instant::now();
        loop {
            match self.socket.as_raw_socket().send(&bytes) {
                Ok(n) if n == CAN_MTU => return Ok(()),
                Ok(n) => {
                    return Err(io::Error::other(format!(
                        "short write: {n} of {CAN_MTU} bytes"
                    )))
                }
                Err(e)
                    if e.raw_os_error() == Some(nix::libc::ENOBUFS)
                        && started.elapsed() < patience =>
                {
                    std::thread::sleep(Duration::from_micros(100));
                }
                Err(e) => return Err(e),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn can_frame_bytes_round_trip() {
        let frames = [
            frame(0x123, 3, [1, 2, 3, 0, 0, 0, 0, 0]),
            frame(0x18FF_0001 | CAN_EFF_FLAG, 8, [9; 8]),
            frame(0x7FF | CAN_RTR_FLAG, 4, [0; 8]),
            frame(0x100, 15, [0xAA; 8]),
        ];
        for f in frames {
            assert_eq!(parse(&to_bytes(&f)), Some(f));
        }
        assert_eq!(frames[2].data_len(), 0);
        assert_eq!(frames[3].data_len(), 8);
        assert_eq!((frames[1].id, frames[1].extended), (0x18FF_0001, true));
        assert_eq!(
            to_bytes(&frames[1])[..4],
            (0x18FF_0001 | CAN_EFF_FLAG).to_ne_bytes()
        );
        assert!(parse(&[0; 15]).is_none());
        let mut fd = to_bytes(&frames[0]);
        fd[4] = 12;
        assert!(parse(&fd).is_none(), "CAN FD length");
    }

    #[test]
    fn bytes_beyond_the_dlc_are_zeroed() {
        let f = frame(0x123, 2, [7; 8]);
        assert_eq!(f.data, [7, 7, 0, 0, 0, 0, 0, 0]);
        assert_eq!(
            f,
            CanFrame::new(0x123, false, &[7, 7], Direction::Rx).unwrap()
        );
    }

    #[test]
    fn error_frame_keeps_class_bits() {
        let f = frame(
            CAN_ERR_FLAG | 0x0004 | 0x0040,
            8,
            [0, 0x10, 0, 0, 0, 0, 0x80, 0],
        );
        assert!(f.error && !f.extended);
        assert_eq!(f.id, 0x44);
        let wide = frame(CAN_ERR_FLAG | 0x0800, 8, [0; 8]);
        assert!(wide.error && wide.extended, "class bits above 0x7FF");
        assert_eq!(wide.id, 0x800);
    }

    #[test]
    fn missing_interface_error_text() {
        assert_eq!(iface_state("mbnosuch0"), IfaceState::Missing);
        assert_eq!(iface_state("../x"), IfaceState::Missing);
        let e = iface_error("mbnosuch0", IfaceState::Missing).unwrap();
        assert!(e.contains("`mbnosuch0` not found"), "{e}");
        assert!(iface_error("lo", iface_state("lo"))
            .unwrap()
            .contains("not a CAN"));
    }
}
