//! `mb-host inspect`: what is in the inputs, without converting: sessions, splits, time span,
//! record counts per type, CAN ids with rates, time gaps, dropped records, bad blocks, config
//! and calibration. Streams every record once (memory does not grow with the input).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use mb_rides::mb_log::{EventCode, RecordKind};
use mb_rides::{discover, Issue, IssueKind, Outcome, Record, Rides, Session, SessionKey};

use crate::convert::ConvertError;

/// Silence longer than this between two consecutive records is reported as a gap.
pub const GAP_THRESHOLD_NS: u64 = 1_000_000_000;

#[derive(Debug, Clone, Serialize)]
pub struct InspectReport {
    pub sessions: Vec<SessionReport>,
    /// Files in folders or images that are not logs.
    pub skipped: Vec<IssueReport>,
}

impl InspectReport {
    pub fn data_loss(&self) -> bool {
        self.sessions
            .iter()
            .flat_map(|s| &s.issues)
            .any(|i| i.data_loss)
    }

    /// [`Outcome::DataLost`] when a session lost data, else [`Outcome::Complete`].
    pub fn outcome(&self) -> Outcome {
        if self.data_loss() {
            Outcome::DataLost
        } else {
            Outcome::Complete
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct SessionReport {
    pub name: String,
    /// `box`, `candump` or `orphan` (box log with unreadable header).
    pub kind: &'static str,
    pub device_id: Option<String>,
    pub session: Option<u32>,
    pub firmware: Option<String>,
    pub splits: Vec<SplitReport>,
    pub start_utc: Option<String>,
    pub end_utc: Option<String>,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    pub duration_s: f64,
    pub records: BTreeMap<&'static str, u64>,
    pub can_ids: Vec<CanIdReport>,
    /// Silences longer than [`GAP_THRESHOLD_NS`].
    pub gaps: Vec<GapReport>,
    /// Every change of the MECU's fail-safe state the box logged (its `FailSafe` events).
    pub fail_safe: Vec<FailSafeReport>,
    pub dropped_records: u64,
    pub bad_blocks: Vec<IssueReport>,
    /// Every issue (bad blocks included).
    pub issues: Vec<IssueReport>,
    pub clock_anchors: usize,
    pub clock_steps: usize,
    pub late_records: u64,
    pub config: Option<String>,
    pub calibration: Option<BTreeMap<&'static str, String>>,
}

#[derive(Debug, Clone, Serialize)]
pub struct SplitReport {
    pub file: String,
    pub size: u64,
    pub split: Option<u32>,
    pub start_utc: Option<String>,
    pub config_intact: Option<bool>,
}

#[derive(Debug, Clone, Serialize)]
pub struct CanIdReport {
    /// `0x110` (`0x18DAF110` for 29-bit ids).
    pub id: String,
    pub extended: bool,
    /// DBC message name, if the bus describes it.
    pub name: Option<&'static str>,
    pub count: u64,
    pub rate_hz: f64,
}

/// One logged change of the MECU's fail-safe state.
#[derive(Debug, Clone, Serialize)]
pub struct FailSafeReport {
    pub utc: String,
    /// Fail-safe class 0..4 (0: the errors cleared).
    pub class: u32,
    /// Active error IDs 1..6.
    pub error_ids: Vec<u8>,
}

#[derive(Debug, Clone, Serialize)]
pub struct GapReport {
    pub start_utc: String,
    pub duration_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct IssueReport {
    pub kind: &'static str,
    pub file: String,
    pub offset: Option<u64>,
    pub length: Option<u64>,
    pub count: Option<u64>,
    pub detail: String,
    pub data_loss: bool,
}

impl From<&Issue> for IssueReport {
    fn from(i: &Issue) -> Self {
        Self {
            kind: i.kind.as_str(),
            file: i.file.clone(),
            offset: i.offset,
            length: i.length,
            count: i.count,
            detail: i.detail.clone(),
            data_loss: i.kind.is_data_loss(),
        }
    }
}

/// RFC 3339 UTC with microseconds.
pub fn utc(ns: u64) -> String {
    let secs = i64::try_from(ns / 1_000_000_000).unwrap_or(i64::MAX);
    let nanos = (ns % 1_000_000_000) as u32;
    match chrono::DateTime::from_timestamp(secs, nanos) {
        Some(t) => t.to_rfc3339_opts(chrono::SecondsFormat::Micros, true),
        None => format!("{ns} ns since 1970"),
    }
}

pub fn inspect<P: AsRef<Path>>(inputs: &[P]) -> Result<InspectReport, ConvertError> {
    Ok(inspect_rides(&discover(inputs)?))
}

pub fn inspect_rides(rides: &Rides) -> InspectReport {
    InspectReport {
        sessions: rides.sessions.iter().map(inspect_session).collect(),
        skipped: rides.skipped.iter().map(IssueReport::from).collect(),
    }
}

fn inspect_session(session: &Session) -> SessionReport {
    let mut records: BTreeMap<&'static str, u64> = BTreeMap::new();
    let mut ids: BTreeMap<(bool, u32), u64> = BTreeMap::new();
    let mut issues = Vec::new();
    let mut gaps = Vec::new();
    let mut fail_safe = Vec::new();
    let mut dropped = 0u64;
    let mut first: Option<u64> = None;
    let mut last: Option<u64> = None;
    let mut stream = session.records();
    for timed in stream.by_ref() {
        *records.entry(timed.record.type_name()).or_default() += 1;
        match &timed.record {
            Record::Issue(issue) => {
                if issue.kind == IssueKind::DroppedRecords {
                    dropped += issue.count.unwrap_or(0);
                }
                issues.push(IssueReport::from(&**issue));
                continue;
            }
            Record::Can(frame) => *ids.entry((frame.extended, frame.id)).or_default() += 1,
            Record::Box(RecordKind::Event(e)) if e.code == EventCode::FailSafe => {
                fail_safe.push(FailSafeReport {
                    utc: utc(timed.time_ns),
                    class: e.arg0,
                    error_ids: (1..=6u8)
                        .filter(|id| e.arg1 & (1 << (id - 1)) != 0)
                        .collect(),
                });
            }
            Record::Box(_) => {}
        }
        let t = timed.time_ns;
        if let Some(prev) = last {
            if t.saturating_sub(prev) > GAP_THRESHOLD_NS {
                gaps.push(GapReport {
                    start_utc: utc(prev),
                    duration_s: (t - prev) as f64 / 1e9,
                });
            }
        }
        first.get_or_insert(t);
        last = Some(t);
    }
    let clock = stream.clock().clone();
    let duration_s = match (first, last) {
        (Some(a), Some(b)) => b.saturating_sub(a) as f64 / 1e9,
        _ => 0.0,
    };
    let can_ids = ids
        .into_iter()
        .map(|((extended, id), count)| CanIdReport {
            id: if extended {
                format!("0x{id:08X}")
            } else {
                format!("0x{id:03X}")
            },
            extended,
            name: (!extended)
                .then(|| u16::try_from(id).ok())
                .flatten()
                .and_then(mb_rides::scooter_bus::meta::message_by_id)
                .map(|m| m.name),
            count,
            rate_hz: if duration_s > 0.0 {
                count as f64 / duration_s
            } else {
                0.0
            },
        })
        .collect();
    let header = session.file_header();
    let (kind, device_id, number) = match &session.key {
        SessionKey::Box { device_id, session } => {
            ("box", Some(format!("{device_id:016x}")), Some(*session))
        }
        SessionKey::Candump { .. } => ("candump", None, None),
        SessionKey::Orphan { .. } => ("orphan", None, None),
    };
    let bad_blocks = issues
        .iter()
        .filter(|i| i.kind == IssueKind::BadBlock.as_str())
        .cloned()
        .collect();
    SessionReport {
        name: session.name(),
        kind,
        device_id,
        session: number,
        firmware: header.map(|h| {
            let f = h.firmware;
            format!("{}.{}.{} ({:08x})", f.major, f.minor, f.patch, f.build)
        }),
        splits: session
            .splits
            .iter()
            .map(|s| SplitReport {
                file: s.name(),
                size: s.size,
                split: s.split_counter(),
                start_utc: s.start_ns.map(utc),
                config_intact: s.header().map(|h| h.config_intact),
            })
            .collect(),
        start_utc: first.map(utc),
        end_utc: last.map(utc),
        start_ns: first,
        end_ns: last,
        duration_s,
        records,
        can_ids,
        gaps,
        fail_safe,
        dropped_records: dropped,
        bad_blocks,
        issues,
        clock_anchors: clock.anchors().len(),
        clock_steps: clock.steps().len(),
        late_records: stream.late(),
        config: session.header().map(|h| h.config.clone()),
        calibration: header.map(|h| calibration_map(&h.calibration)),
    }
}

/// The calibration's fields as text (the inspect report's and the MCAP `calibration` metadata).
pub(crate) fn calibration_map(c: &mb_rides::mb_log::Calibration) -> BTreeMap<&'static str, String> {
    let mut m = BTreeMap::new();
    m.insert(
        "injector_flow_ug_per_s",
        c.injector_flow_ug_per_s.to_string(),
    );
    m.insert(
        "injector_ref_pressure_kpa",
        c.injector_ref_pressure_kpa.to_string(),
    );
    m.insert("fuel_pressure_kpa", c.fuel_pressure_kpa.to_string());
    m.insert(
        "fuel_density_15c_g_per_m3",
        c.fuel_density_15c_g_per_m3.to_string(),
    );
    m.insert(
        "dead_time_us_by_battery_mv",
        c.dead_time
            .points()
            .iter()
            .map(|p| format!("{}:{}", p.battery_mv, p.dead_time_us))
            .collect::<Vec<_>>()
            .join(" "),
    );
    m.insert(
        "wheel_circumference_um",
        c.wheel_circumference_um.to_string(),
    );
    m.insert("wheel_pulses_per_rev", c.wheel_pulses_per_rev.to_string());
    m.insert("crank_teeth_per_rev", c.crank_teeth_per_rev.to_string());
    m.insert("crank_missing_teeth", c.crank_missing_teeth.to_string());
    m.insert("tdc_after_gap_ddeg", c.tdc_after_gap_ddeg.to_string());
    m.insert("can_bitrate", c.can_bitrate.to_string());
    m
}

/// The human-readable report.
pub fn render_text(report: &InspectReport) -> String {
    let mut o = String::new();
    for (i, s) in report.sessions.iter().enumerate() {
        let _ = writeln!(o, "session {}: {} [{}]", i + 1, s.name, s.kind);
        if let Some(fw) = &s.firmware {
            let _ = writeln!(o, "  firmware  {fw}");
        }
        let _ = writeln!(
            o,
            "  time      {} .. {} ({:.3} s)",
            s.start_utc.as_deref().unwrap_or("-"),
            s.end_utc.as_deref().unwrap_or("-"),
            s.duration_s
        );
        let _ = writeln!(
            o,
            "  clock     {} anchor(s), {} step(s), {} late record(s)",
            s.clock_anchors, s.clock_steps, s.late_records
        );
        let _ = writeln!(o, "  splits    {}", s.splits.len());
        for sp in &s.splits {
            let _ = writeln!(
                o,
                "    {:>5}  {:>12} B  {}  {}",
                sp.split.map_or("-".to_string(), |n| n.to_string()),
                sp.size,
                sp.start_utc.as_deref().unwrap_or("-"),
                sp.file
            );
        }
        let _ = writeln!(o, "  records");
        for (kind, n) in &s.records {
            let _ = writeln!(o, "    {kind:<14} {n:>10}");
        }
        let _ = writeln!(o, "  CAN ids   {}", s.can_ids.len());
        for c in &s.can_ids {
            let _ = writeln!(
                o,
                "    {:<11} {:<16} {:>9} frames {:>9.2} Hz",
                c.id,
                c.name.unwrap_or(""),
                c.count,
                c.rate_hz
            );
        }
        let _ = writeln!(o, "  gaps      {}", s.gaps.len());
        for g in &s.gaps {
            let _ = writeln!(o, "    {} for {:.3} s", g.start_utc, g.duration_s);
        }
        let _ = writeln!(o, "  fail-safe {}", s.fail_safe.len());
        for f in &s.fail_safe {
            let ids: Vec<String> = f.error_ids.iter().map(u8::to_string).collect();
            let _ = writeln!(
                o,
                "    {} class {} error IDs {}",
                f.utc,
                f.class,
                ids.join(",")
            );
        }
        let _ = writeln!(o, "  dropped   {} record(s)", s.dropped_records);
        let _ = writeln!(o, "  bad blocks {}", s.bad_blocks.len());
        let _ = writeln!(o, "  issues    {}", s.issues.len());
        for issue in &s.issues {
            let _ = writeln!(
                o,
                "    {}: {}{}: {}",
                issue.file,
                issue.kind,
                issue
                    .offset
                    .map_or(String::new(), |x| format!(" at byte {x}")),
                issue.detail
            );
        }
        if let Some(cal) = &s.calibration {
            let _ = writeln!(o, "  calibration");
            for (k, v) in cal {
                let _ = writeln!(o, "    {k:<28} {v}");
            }
        }
        if let Some(config) = &s.config {
            let _ = writeln!(o, "  config");
            for line in config.lines() {
                let _ = writeln!(o, "    | {line}");
            }
        }
    }
    if !report.skipped.is_empty() {
        let _ = writeln!(o, "skipped files");
        for s in &report.skipped {
            let _ = writeln!(o, "  {}: {} ({})", s.file, s.kind, s.detail);
        }
    }
    o
}
