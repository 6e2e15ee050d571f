//! Record types and their byte encoding (LOG_FORMAT.md section 4).
//!
//! A record is `type: u8, len: u8, dt: i32, body: [u8; len]`; `t_us = block base + dt`.

/// Bytes before a record's body: type, body length, signed µs delta to the block base.
pub const RECORD_HEADER_LEN: usize = 6;

/// Record type codes (the `type` byte). Codes not listed here are skipped by readers.
pub mod type_code {
    pub const CAN: u8 = 0x01;
    /// Reserved for CAN FD frames (data up to 64 bytes); not written by format 1.0.
    pub const CAN_FD_RESERVED: u8 = 0x02;
    pub const CRANK_TOOTH: u8 = 0x10;
    pub const ENGINE_SPEED: u8 = 0x11;
    pub const INJECTION: u8 = 0x12;
    pub const IGNITION: u8 = 0x13;
    pub const IMU: u8 = 0x20;
    pub const BATTERY: u8 = 0x30;
    pub const RTC_SYNC: u8 = 0x31;
    pub const EVENT: u8 = 0x40;
    pub const DROPPED: u8 = 0x41;
}

/// One decoded record: absolute monotonic time (µs since box power-up) and payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Record {
    pub t_us: u64,
    pub kind: RecordKind,
}

impl Record {
    pub const fn new(t_us: u64, kind: RecordKind) -> Self {
        Self { t_us, kind }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RecordKind {
    /// A classic CAN frame seen (rx) or sent (tx) by the box. `t_us` = reception time.
    Can(CanFrame),
    /// One crank tooth edge. `t_us` = edge time.
    CrankTooth(CrankTooth),
    /// Engine speed as one crank revolution period. `t_us` = end of the revolution.
    EngineSpeed(EngineSpeed),
    /// One injection pulse. `t_us` = pulse start (injector opens).
    Injection(InjectionPulse),
    /// One ignition event. `t_us` = spark time.
    Ignition(IgnitionEvent),
    /// One 6-axis IMU sample with filtered orientation. `t_us` = sample time.
    Imu(ImuSample),
    /// Battery (supply) voltage. `t_us` = sample time.
    Battery(BatteryVoltage),
    /// UTC from a clock source against the monotonic clock. `t_us` = the same instant.
    RtcSync(RtcSync),
    /// A discrete event / marker.
    Event(Event),
    /// Records the box had to drop (queue full, card stall).
    Dropped(Dropped),
}

/// Direction of a CAN frame relative to the node that logged it (the box, or the host's
/// interface). The host tools use this same type (`mb_rides::Direction` re-exports it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Direction {
    #[default]
    Rx,
    Tx,
}

impl Direction {
    /// `rx` / `tx`.
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Rx => "rx",
            Direction::Tx => "tx",
        }
    }
}

/// Classic CAN frame. Bytes of `data` beyond [`CanFrame::data_len`] are not stored
/// (they decode as zero); use [`CanFrame::new`] to build normalised frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct CanFrame {
    /// 11-bit (standard) or 29-bit (extended) identifier, without flag bits.
    pub id: u32,
    pub extended: bool,
    pub rtr: bool,
    /// An error frame as reported by the controller (SocketCAN CAN_ERR_FLAG semantics).
    pub error: bool,
    pub direction: Direction,
    /// The DLC code from the wire, 0..=15 (9..=15 mean 8 data bytes in classic CAN).
    pub dlc: u8,
    pub data: [u8; 8],
}

impl CanFrame {
    /// A data frame with `data.len()` bytes (None if > 8 bytes or the id does not fit).
    pub fn new(id: u32, extended: bool, data: &[u8], direction: Direction) -> Option<Self> {
        if data.len() > 8 || id > if extended { 0x1FFF_FFFF } else { 0x7FF } {
            return None;
        }
        let mut d = [0u8; 8];
        d[..data.len()].copy_from_slice(data);
        Some(Self {
            id,
            extended,
            rtr: false,
            error: false,
            direction,
            dlc: data.len() as u8,
            data: d,
        })
    }
    /// Number of data bytes carried: 0 for RTR, else min(dlc, 8).
    pub fn data_len(&self) -> usize {
        if self.rtr {
            0
        } else {
            usize::from(self.dlc.min(8))
        }
    }
    /// The carried data bytes.
    pub fn data(&self) -> &[u8] {
        &self.data[..self.data_len()]
    }
    /// The id word as stored: SocketCAN layout (bit 31 EFF, bit 30 RTR, bit 29 ERR).
    pub fn id_word(&self) -> u32 {
        self.id
            | (u32::from(self.extended) << 31)
            | (u32::from(self.rtr) << 30)
            | (u32::from(self.error) << 29)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct CrankTooth {
    /// Tooth index: 0 = first tooth after the missing-tooth gap.
    pub tooth: u8,
    /// Time since the previous tooth edge, µs.
    pub period_us: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct EngineSpeed {
    /// Duration of the last full crank revolution, µs; 0 = engine stopped.
    /// rpm = 60e6 / rev_period_us.
    pub rev_period_us: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct InjectionPulse {
    /// Electrical pulse width (injector driver on-time), µs. Dead time is NOT subtracted.
    pub width_us: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct IgnitionEvent {
    /// Spark angle relative to TDC in 0.1 deg; positive = before TDC (advance).
    pub advance_ddeg: i16,
    /// Coil dwell time, µs; 0 = not measured.
    pub dwell_us: u16,
}

/// Vehicle frame ISO 8855: x forward, y left, z up. Roll positive = leaning right,
/// pitch positive = nose down.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ImuSample {
    /// Raw acceleration, 0.01 m/s^2 per LSB (x, y, z).
    pub accel_cms2: [i16; 3],
    /// Raw angular rate, 0.1 deg/s per LSB (x, y, z).
    pub gyro_ddps: [i16; 3],
    /// Complementary-filtered roll, 0.01 deg.
    pub roll_cdeg: i16,
    /// Complementary-filtered pitch, 0.01 deg.
    pub pitch_cdeg: i16,
    /// Filtered longitudinal acceleration with gravity removed, 0.01 m/s^2.
    pub long_accel_cms2: i16,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct BatteryVoltage {
    pub millivolts: u16,
}

/// Where an [`RtcSync`]'s UTC came from.
pub mod rtc_source {
    /// The box's own RTC.
    pub const BOX_RTC: u8 = 0;
    /// A GNSS receiver.
    pub const GNSS: u8 = 1;
    /// Set by the host / user (e.g. over CAN or USB).
    pub const HOST: u8 = 2;
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct RtcSync {
    /// UTC, µs since 1970-01-01T00:00:00Z.
    pub unix_us: i64,
    /// One of [`rtc_source`].
    pub source: u8,
}

/// Event codes (u16 on disk). Unknown codes decode as `Other` and round-trip unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EventCode {
    /// arg0: trigger (0 power-on/auto, 1 HMI command, 2 config).
    RecordingStart,
    /// arg0: reason (0 unknown, 1 HMI command, 2 card full, 3 supply low, 4 split, 5 config).
    RecordingStop,
    /// arg0: new driving mode, arg1: previous (values of the DBC driving-mode signal).
    ModeChange,
    /// arg0: new fail-safe class (0..=4), arg1: active error-ID bitmask (bit n = ID n).
    FailSafe,
    /// arg0: config line number (1-based, 0 = whole file), arg1: error code.
    ConfigError,
    /// arg0: card error code, arg1: detail.
    CardError,
    /// arg0: stall duration in µs.
    CardStall,
    /// arg0: user marker number.
    Marker,
    /// arg0: HMI command code, arg1: value (as in the DBC HMI command message).
    HmiCommand,
    /// arg0: cruise state, arg1: set speed in 0.01 km/h.
    Cruise,
    /// The file ends here and recording continues in split `arg0`.
    Split,
    Other(u16),
}

impl EventCode {
    pub const fn to_u16(self) -> u16 {
        match self {
            Self::RecordingStart => 1,
            Self::RecordingStop => 2,
            Self::ModeChange => 3,
            Self::FailSafe => 4,
            Self::ConfigError => 5,
            Self::CardError => 6,
            Self::CardStall => 7,
            Self::Marker => 8,
            Self::HmiCommand => 9,
            Self::Cruise => 10,
            Self::Split => 11,
            Self::Other(c) => c,
        }
    }
    pub const fn from_u16(c: u16) -> Self {
        match c {
            1 => Self::RecordingStart,
            2 => Self::RecordingStop,
            3 => Self::ModeChange,
            4 => Self::FailSafe,
            5 => Self::ConfigError,
            6 => Self::CardError,
            7 => Self::CardStall,
            8 => Self::Marker,
            9 => Self::HmiCommand,
            10 => Self::Cruise,
            11 => Self::Split,
            c => Self::Other(c),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Event {
    pub code: EventCode,
    pub arg0: u32,
    pub arg1: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Dropped {
    /// Records dropped since the previous `Dropped` record.
    pub since_last: u32,
    /// Records dropped since the file started.
    pub total: u32,
}

/// Why a record inside a verified block could not be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RecordErrorKind {
    /// The record header or body runs past the block's payload.
    Truncated,
    /// The body is shorter than this type needs.
    TooShort { need: u8, got: u8 },
    /// A field holds a value the format forbids (named).
    InvalidField(&'static str),
    /// block base + dt is outside u64.
    TimeOverflow,
}

/// A bad record. `payload_offset` is the record's offset inside the block payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RecordError {
    pub payload_offset: u16,
    pub type_code: u8,
    pub kind: RecordErrorKind,
}

impl core::fmt::Display for RecordError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "record type {:#04x} at payload offset {}: ",
            self.type_code, self.payload_offset
        )?;
        match self.kind {
            RecordErrorKind::Truncated => f.write_str("runs past the block payload"),
            RecordErrorKind::TooShort { need, got } => {
                write!(f, "body {got} bytes, needs {need}")
            }
            RecordErrorKind::InvalidField(name) => write!(f, "invalid field {name}"),
            RecordErrorKind::TimeOverflow => f.write_str("timestamp overflows u64"),
        }
    }
}

impl core::error::Error for RecordError {}

/// Errors from the encoders.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EncodeError {
    /// A field value the format cannot represent (named).
    InvalidField(&'static str),
    /// The config text is too large for the header (u32 length).
    ConfigTooLarge,
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::InvalidField(n) => write!(f, "cannot encode field {n}"),
            Self::ConfigTooLarge => f.write_str("config text too large"),
        }
    }
}

impl core::error::Error for EncodeError {}

impl RecordKind {
    /// The type byte.
    pub fn type_code(&self) -> u8 {
        use type_code::*;
        match self {
            Self::Can(_) => CAN,
            Self::CrankTooth(_) => CRANK_TOOTH,
            Self::EngineSpeed(_) => ENGINE_SPEED,
            Self::Injection(_) => INJECTION,
            Self::Ignition(_) => IGNITION,
            Self::Imu(_) => IMU,
            Self::Battery(_) => BATTERY,
            Self::RtcSync(_) => RTC_SYNC,
            Self::Event(_) => EVENT,
            Self::Dropped(_) => DROPPED,
        }
    }

    /// Body length in bytes (without the 6-byte record header).
    pub fn body_len(&self) -> usize {
        match self {
            Self::Can(c) => 6 + c.data_len(),
            Self::CrankTooth(_) => 5,
            Self::EngineSpeed(_) => 4,
            Self::Injection(_) => 4,
            Self::Ignition(_) => 4,
            Self::Imu(_) => 18,
            Self::Battery(_) => 2,
            Self::RtcSync(_) => 9,
            Self::Event(_) => 10,
            Self::Dropped(_) => 8,
        }
    }

    /// Total encoded size including the record header.
    pub fn encoded_len(&self) -> usize {
        RECORD_HEADER_LEN + self.body_len()
    }

    /// Check that the record can be encoded such that it decodes to itself.
    pub fn validate(&self) -> Result<(), EncodeError> {
        if let Self::Can(c) = self {
            let max = if c.extended { 0x1FFF_FFFF } else { 0x7FF };
            if c.id > max {
                return Err(EncodeError::InvalidField("can.id"));
            }
            if c.dlc > 15 {
                return Err(EncodeError::InvalidField("can.dlc"));
            }
        }
        Ok(())
    }

    /// Write the body into `out` (exactly `body_len()` bytes). Call `validate` first.
    pub(crate) fn write_body(&self, out: &mut [u8]) {
        let mut w = Put { out, pos: 0 };
        match self {
            Self::Can(c) => {
                w.put(&c.id_word().to_le_bytes());
                w.put(&[u8::from(c.direction == Direction::Tx), c.dlc]);
                w.put(c.data());
            }
            Self::CrankTooth(c) => {
                w.put(&[c.tooth]);
                w.put(&c.period_us.to_le_bytes());
            }
            Self::EngineSpeed(e) => w.put(&e.rev_period_us.to_le_bytes()),
            Self::Injection(i) => w.put(&i.width_us.to_le_bytes()),
            Self::Ignition(i) => {
                w.put(&i.advance_ddeg.to_le_bytes());
                w.put(&i.dwell_us.to_le_bytes());
            }
            Self::Imu(s) => {
                for v in s.accel_cms2.iter().chain(s.gyro_ddps.iter()) {
                    w.put(&v.to_le_bytes());
                }
                w.put(&s.roll_cdeg.to_le_bytes());
                w.put(&s.pitch_cdeg.to_le_bytes());
                w.put(&s.long_accel_cms2.to_le_bytes());
            }
            Self::Battery(b) => w.put(&b.millivolts.to_le_bytes()),
            Self::RtcSync(r) => {
                w.put(&r.unix_us.to_le_bytes());
                w.put(&[r.source]);
            }
            Self::Event(e) => {
                w.put(&e.code.to_u16().to_le_bytes());
                w.put(&e.arg0.to_le_bytes());
                w.put(&e.arg1.to_le_bytes());
            }
            Self::Dropped(d) => {
                w.put(&d.since_last.to_le_bytes());
                w.put(&d.total.to_le_bytes());
            }
        }
    }

    /// Decode a body of a known type. `Ok(None)` = unknown type (skip it).
    /// Bodies longer than needed are accepted (fields appended by later minors are ignored).
    pub fn decode_body(type_code: u8, body: &[u8]) -> Result<Option<Self>, RecordErrorKind> {
        use type_code::*;
        let need: usize = match type_code {
            CAN => 6,
            CRANK_TOOTH => 5,
            ENGINE_SPEED | INJECTION | IGNITION => 4,
            IMU => 18,
            BATTERY => 2,
            RTC_SYNC => 9,
            EVENT => 10,
            DROPPED => 8,
            _ => return Ok(None),
        };
        if body.len() < need {
            return Err(RecordErrorKind::TooShort {
                need: need as u8,
                got: body.len().min(255) as u8,
            });
        }
        let mut r = Get { buf: body, pos: 0 };
        let kind = match type_code {
            CAN => {
                let word = r.u32();
                let info = r.u8();
                let dlc = r.u8();
                if info & !1 != 0 {
                    return Err(RecordErrorKind::InvalidField("can.info"));
                }
                if dlc > 15 {
                    return Err(RecordErrorKind::InvalidField("can.dlc"));
                }
                let mut c = CanFrame {
                    id: word & 0x1FFF_FFFF,
                    extended: word & (1 << 31) != 0,
                    rtr: word & (1 << 30) != 0,
                    error: word & (1 << 29) != 0,
                    direction: if info & 1 != 0 {
                        Direction::Tx
                    } else {
                        Direction::Rx
                    },
                    dlc,
                    data: [0; 8],
                };
                if !c.extended && c.id > 0x7FF {
                    return Err(RecordErrorKind::InvalidField("can.id"));
                }
                let n = c.data_len();
                let data = body.get(6..6 + n).ok_or(RecordErrorKind::TooShort {
                    need: (6 + n) as u8,
                    got: body.len().min(255) as u8,
                })?;
                c.data[..n].copy_from_slice(data);
                Self::Can(c)
            }
            CRANK_TOOTH => Self::CrankTooth(CrankTooth {
                tooth: r.u8(),
                period_us: r.u32(),
            }),
            ENGINE_SPEED => Self::EngineSpeed(EngineSpeed {
                rev_period_us: r.u32(),
            }),
            INJECTION => Self::Injection(InjectionPulse { width_us: r.u32() }),
            IGNITION => Self::Ignition(IgnitionEvent {
                advance_ddeg: r.i16(),
                dwell_us: r.u16(),
            }),
            IMU => Self::Imu(ImuSample {
                accel_cms2: [r.i16(), r.i16(), r.i16()],
                gyro_ddps: [r.i16(), r.i16(), r.i16()],
                roll_cdeg: r.i16(),
                pitch_cdeg: r.i16(),
                long_accel_cms2: r.i16(),
            }),
            BATTERY => Self::Battery(BatteryVoltage {
                millivolts: r.u16(),
            }),
            RTC_SYNC => Self::RtcSync(RtcSync {
                unix_us: r.u64() as i64,
                source: r.u8(),
            }),
            EVENT => Self::Event(Event {
                code: EventCode::from_u16(r.u16()),
                arg0: r.u32(),
                arg1: r.u32(),
            }),
            _ => Self::Dropped(Dropped {
                since_last: r.u32(),
                total: r.u32(),
            }),
        };
        Ok(Some(kind))
    }
}

/// Bounded little-endian writer; the caller sized `out` exactly, extra writes are dropped.
struct Put<'a> {
    out: &'a mut [u8],
    pos: usize,
}

impl Put<'_> {
    fn put(&mut self, bytes: &[u8]) {
        if let Some(dst) = self.out.get_mut(self.pos..self.pos + bytes.len()) {
            dst.copy_from_slice(bytes);
        }
        self.pos += bytes.len();
    }
}

/// Little-endian reader over a body whose length was checked; reads past the end give 0.
pub(crate) struct Get<'a> {
    pub(crate) buf: &'a [u8],
    pub(crate) pos: usize,
}

impl Get<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut x = [0u8; N];
        if let Some(src) = self.buf.get(self.pos..self.pos + N) {
            x.copy_from_slice(src);
        }
        self.pos += N;
        x
    }
    pub(crate) fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    pub(crate) fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    pub(crate) fn i16(&mut self) -> i16 {
        i16::from_le_bytes(self.take())
    }
    pub(crate) fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    pub(crate) fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
}

/// Decode the record starting at `pos` in a data block payload.
/// Returns the item (None = unknown type, skipped) and the offset of the next record,
/// or `None` as next offset when the payload cannot be walked further.
pub(crate) fn decode_record_at(
    payload: &[u8],
    pos: usize,
    base_t_us: u64,
) -> (Option<Result<Record, RecordError>>, Option<usize>) {
    let (type_code, next) = record_span_at(payload, pos);
    let err = |kind| RecordError {
        payload_offset: pos.min(u16::MAX as usize) as u16,
        type_code,
        kind,
    };
    // The span ends within the payload, so header and body are there.
    let (Some(hdr), Some(body)) = (
        payload.get(pos..pos + RECORD_HEADER_LEN),
        next.and_then(|end| payload.get(pos + RECORD_HEADER_LEN..end)),
    ) else {
        return (Some(Err(err(RecordErrorKind::Truncated))), None);
    };
    let dt = i32::from_le_bytes([hdr[2], hdr[3], hdr[4], hdr[5]]);
    let item = match RecordKind::decode_body(type_code, body) {
        Ok(None) => None,
        Ok(Some(kind)) => Some(match base_t_us.checked_add_signed(i64::from(dt)) {
            Some(t_us) => Ok(Record { t_us, kind }),
            None => Err(err(RecordErrorKind::TimeOverflow)),
        }),
        Err(kind) => Some(Err(err(kind))),
    };
    (item, next)
}

/// Type byte of the record at `pos` and the offset of the next one (None when its header or
/// body runs past the payload), without decoding its body: the walk [`decode_record_at`] uses.
pub(crate) fn record_span_at(payload: &[u8], pos: usize) -> (u8, Option<usize>) {
    let type_code = payload.get(pos).copied().unwrap_or(0);
    let next = payload
        .get(pos + 1)
        .map(|&len| pos + RECORD_HEADER_LEN + usize::from(len))
        .filter(|&end| end <= payload.len());
    (type_code, next)
}

/// Iterator over the records of one data block payload. Unknown record types are skipped
/// (counted in [`Records::unknown_skipped`]); a bad record yields `Err` and iteration goes on
/// with the next one when its length is intact.
#[derive(Debug, Clone)]
pub struct Records<'a> {
    payload: &'a [u8],
    pos: Option<usize>,
    base_t_us: u64,
    unknown: u32,
}

impl<'a> Records<'a> {
    pub fn new(payload: &'a [u8], base_t_us: u64) -> Self {
        Self {
            payload,
            pos: Some(0),
            base_t_us,
            unknown: 0,
        }
    }
    /// Records of unknown type skipped so far.
    pub fn unknown_skipped(&self) -> u32 {
        self.unknown
    }
}

impl Iterator for Records<'_> {
    type Item = Result<Record, RecordError>;
    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let pos = self.pos?;
            if pos >= self.payload.len() {
                self.pos = None;
                return None;
            }
            let (item, next) = decode_record_at(self.payload, pos, self.base_t_us);
            self.pos = next;
            match item {
                Some(x) => return Some(x),
                None => self.unknown += 1,
            }
        }
    }
}
