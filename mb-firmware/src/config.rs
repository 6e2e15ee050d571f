//! The configuration file on the card (`/MBCONFIG.TXT`).
//!
//! Plain `key = value` lines; `#` starts a comment; blank lines are ignored;
//! keys are case-sensitive. Unknown keys are errors (a typo must not silently
//! fall back to a default). Any error rejects the whole file: the box logs a
//! config-error event naming the line and key, reports it on the bus, and
//! records with [`Config::default`].
//!
//! ```text
//! # recording rates per source
//! imu_hz          = 200        # 25, 50, 100, 200, 500 or 1000
//! engine_every_rev = 1         # engine-speed record every n-th revolution (0 = off)
//! injection       = on         # each injection pulse
//! ignition        = on         # each ignition event
//! battery_hz      = 10         # 0..=100
//! can_tx          = off        # also log the box's own MB_* frames (direction "sent")
//! rtc_sync_s      = 10         # RTC-sync record period, 1..=3600
//! # splits
//! split_mib       = 64         # 1..=4095 (FAT32 file limit)
//! split_s         = 600        # 0 = no time split
//! # CAN selection, evaluated in order, first match wins
//! can = accept range 0x100-0x1FF
//! can = accept id 0x300 every 100ms
//! can = accept mask 0x400/0x700 count 10
//! can = reject range 0x000-0x7FF
//! can = accept ext range 0x18FF0000-0x18FFFFFF
//! ```

use crate::selection::{Action, IdMatch, Prescaler, Rule, MAX_RULES};
use heapless::String;

/// Name of the config file in the card's root directory (8.3).
pub const CONFIG_FILE_NAME: &str = "MBCONFIG.TXT";
/// Larger files are rejected (bounded RAM).
pub const MAX_CONFIG_BYTES: usize = 4096;

/// The configured CAN rules, in file order (no prescaler state: that lives in
/// the acquisition side's `CanSelection`).
pub type CanRules = heapless::Vec<Rule, MAX_RULES>;

/// Recording rates and splits, as configured.
#[derive(Debug, Clone)]
pub struct Config {
    pub imu_hz: u16,
    pub engine_every_rev: u16,
    pub injection: bool,
    pub ignition: bool,
    pub battery_hz: u16,
    pub rtc_sync_s: u16,
    pub split_bytes: u32,
    /// 0 = split on size only.
    pub split_s: u32,
    /// Log the frames the box sends itself (`MB_*`, direction "sent"), through the same
    /// CAN selection; off by default, since the controller does not receive its own frames.
    pub can_tx: bool,
    /// CAN selection rules (empty = log every frame); `CanSelection::new` runs them.
    pub can: CanRules,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            imu_hz: 200,
            engine_every_rev: 1,
            injection: true,
            ignition: true,
            battery_hz: 10,
            rtc_sync_s: 10,
            split_bytes: 64 * 1024 * 1024,
            split_s: 600,
            can_tx: false,
            can: CanRules::new(),
        }
    }
}

/// What was wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigErrorKind {
    /// The file is larger than [`MAX_CONFIG_BYTES`].
    TooLarge,
    /// Not UTF-8.
    NotText,
    /// A line without `=`.
    MissingEquals,
    UnknownKey,
    /// The value does not parse or is out of range.
    BadValue,
    /// More CAN rules than the selection holds.
    TooManyRules,
}

/// An error with its place in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// 1-based line number (0 for whole-file errors).
    pub line: u32,
    /// The key on that line, truncated to 16 bytes.
    pub key: String<16>,
    pub kind: ConfigErrorKind,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{}:{}: key '{}': {:?}",
            CONFIG_FILE_NAME, self.line, self.key, self.kind
        )
    }
}

fn err(line: u32, key: &str, kind: ConfigErrorKind) -> ConfigError {
    let mut k = String::new();
    for c in key.chars() {
        if k.push(c).is_err() {
            break;
        }
    }
    ConfigError { line, key: k, kind }
}

/// Parse the file's bytes.
pub fn parse(bytes: &[u8]) -> Result<Config, ConfigError> {
    if bytes.len() > MAX_CONFIG_BYTES {
        return Err(err(0, "", ConfigErrorKind::TooLarge));
    }
    let text = core::str::from_utf8(bytes).map_err(|e| {
        let line = bytes
            .get(..e.valid_up_to())
            .map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count() as u32 + 1);
        err(line, "", ConfigErrorKind::NotText)
    })?;
    let mut cfg = Config::default();
    for (idx, raw) in text.lines().enumerate() {
        let line_no = idx as u32 + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            return Err(err(line_no, line, ConfigErrorKind::MissingEquals));
        };
        let (key, value) = (key.trim(), value.trim());
        let bad = || err(line_no, key, ConfigErrorKind::BadValue);
        match key {
            "imu_hz" => {
                cfg.imu_hz = num(value)
                    .filter(|v| [25, 50, 100, 200, 500, 1000].contains(v))
                    .ok_or_else(bad)? as u16
            }
            "engine_every_rev" => {
                cfg.engine_every_rev = ranged(value, 0, 1000).ok_or_else(bad)? as u16
            }
            "injection" => cfg.injection = on_off(value).ok_or_else(bad)?,
            "ignition" => cfg.ignition = on_off(value).ok_or_else(bad)?,
            "can_tx" => cfg.can_tx = on_off(value).ok_or_else(bad)?,
            "battery_hz" => cfg.battery_hz = ranged(value, 0, 100).ok_or_else(bad)? as u16,
            "rtc_sync_s" => cfg.rtc_sync_s = ranged(value, 1, 3600).ok_or_else(bad)? as u16,
            "split_mib" => {
                cfg.split_bytes = ranged(value, 1, 4095).ok_or_else(bad)? as u32 * 1024 * 1024
            }
            "split_s" => cfg.split_s = ranged(value, 0, 86_400).ok_or_else(bad)? as u32,
            "can" => {
                let rule = parse_rule(value).ok_or_else(bad)?;
                cfg.can
                    .push(rule)
                    .map_err(|_| err(line_no, key, ConfigErrorKind::TooManyRules))?;
            }
            _ => return Err(err(line_no, key, ConfigErrorKind::UnknownKey)),
        }
    }
    Ok(cfg)
}

fn num(s: &str) -> Option<u64> {
    if let Some(hex) = s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        u64::from_str_radix(hex, 16).ok()
    } else {
        s.parse().ok()
    }
}

fn ranged(s: &str, lo: u64, hi: u64) -> Option<u64> {
    num(s).filter(|v| (lo..=hi).contains(v))
}

fn on_off(s: &str) -> Option<bool> {
    match s {
        "on" | "true" | "1" => Some(true),
        "off" | "false" | "0" => Some(false),
        _ => None,
    }
}

/// `accept|reject [ext] (range LO-HI | mask VALUE/MASK | id ID) [count N | every Nms]`
fn parse_rule(s: &str) -> Option<Rule> {
    let mut words = s.split_whitespace();
    let accept = match words.next()? {
        "accept" => true,
        "reject" => false,
        _ => return None,
    };
    let mut kind = words.next()?;
    let extended = kind == "ext";
    if extended {
        kind = words.next()?;
    }
    let id_limit = if extended { 0x1FFF_FFFF } else { 0x7FF };
    let arg = words.next()?;
    let ids = match kind {
        "range" => {
            let (lo, hi) = arg.split_once('-')?;
            let (lo, hi) = (
                ranged(lo, 0, id_limit)? as u32,
                ranged(hi, 0, id_limit)? as u32,
            );
            if lo > hi {
                return None;
            }
            IdMatch::Range { lo, hi, extended }
        }
        "mask" => {
            let (v, m) = arg.split_once('/')?;
            IdMatch::Mask {
                value: ranged(v, 0, id_limit)? as u32,
                mask: ranged(m, 0, id_limit)? as u32,
                extended,
            }
        }
        "id" => {
            let id = ranged(arg, 0, id_limit)? as u32;
            IdMatch::Range {
                lo: id,
                hi: id,
                extended,
            }
        }
        _ => return None,
    };
    let prescaler = match words.next() {
        None => None,
        Some("count") => Some(Prescaler::Count(ranged(words.next()?, 1, 65_535)? as u16)),
        Some("every") => {
            let ms = words.next()?.strip_suffix("ms")?;
            Some(Prescaler::Interval {
                us: ranged(ms, 1, 3_600_000)? as u32 * 1000,
            })
        }
        Some(_) => return None,
    };
    if words.next().is_some() || (!accept && prescaler.is_some()) {
        return None;
    }
    Some(Rule {
        ids,
        action: if accept {
            Action::Accept(prescaler)
        } else {
            Action::Reject
        },
    })
}
