//! Sessions, splits and the merged, timed record stream of one session.

use mb_log::header::FileHeader;
use mb_log::record::{type_code, RecordKind};

use crate::boxlog::{LogHeader, LogItem, LogReader};
use crate::card::Location;
use crate::clock::{Anchor, ClockModel};
use crate::frame::HostFrame;
use crate::issue::{Issue, IssueKind};
use crate::reorder::{Reorder, Timestamped};

/// What a split file is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SplitKind {
    /// A measurement-box log with a readable header.
    BoxLog(Box<LogHeader>),
    /// A measurement-box log whose header is damaged: its data blocks are still read, with
    /// monotonic time only.
    OrphanBoxLog,
    /// A CAN log file of another tool (candump, Vector ASC/BLF, PEAK TRC, GVRET CSV).
    CanLog(mb_formats::Format),
}

/// One file of a session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    pub location: Location,
    /// File size in bytes.
    pub size: u64,
    pub kind: SplitKind,
    /// UTC of the first record (candump: first line; box log: header anchor), if known.
    pub start_ns: Option<u64>,
}

impl Split {
    pub fn name(&self) -> String {
        self.location.display()
    }

    pub fn header(&self) -> Option<&LogHeader> {
        match &self.kind {
            SplitKind::BoxLog(h) => Some(h),
            _ => None,
        }
    }

    /// Split counter from the header (candump and orphan files: None).
    pub fn split_counter(&self) -> Option<u32> {
        self.header().map(|h| h.header.split)
    }
}

/// Which splits belong together.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SessionKey {
    /// One recording of one box.
    Box { device_id: u64, session: u32 },
    /// A box log without a readable header: a session of its own.
    Orphan { file: String },
    /// A CAN log file (candump, ASC, BLF, TRC, GVRET CSV): a session of its own.
    Candump { file: String },
}

/// One recording: its splits in order, merged into one timeline.
#[derive(Debug, Clone)]
pub struct Session {
    pub key: SessionKey,
    /// Ordered by split counter.
    pub splits: Vec<Split>,
    /// Problems found while grouping (missing or duplicate splits).
    pub issues: Vec<Issue>,
}

impl Session {
    /// Short name: `box 0123456789abcdef session 12`, or the file name.
    pub fn name(&self) -> String {
        match &self.key {
            SessionKey::Box { device_id, session } => {
                format!("box {device_id:016x} session {session}")
            }
            SessionKey::Orphan { file } => format!("{file} (header unreadable)"),
            SessionKey::Candump { file } => file.clone(),
        }
    }

    /// The first split's header (device, firmware, calibration, config).
    pub fn header(&self) -> Option<&LogHeader> {
        self.splits.iter().find_map(|s| s.header())
    }

    pub fn file_header(&self) -> Option<&FileHeader> {
        self.header().map(|h| &h.header)
    }

    pub fn is_candump(&self) -> bool {
        matches!(self.key, SessionKey::Candump { .. })
    }

    /// Start time, for ordering sessions.
    pub fn start_ns(&self) -> Option<u64> {
        self.splits.iter().filter_map(|s| s.start_ns).min()
    }

    /// Total bytes of all splits (for progress).
    pub fn size(&self) -> u64 {
        self.splits.iter().map(|s| s.size).sum()
    }

    /// The clock model: split-header anchors plus every RTC-sync record (a pre-pass over the
    /// files that decodes only the sync records, so it is cheap and memory stays small).
    pub fn clock(&self) -> ClockModel {
        let mut anchors: Vec<Anchor> = self
            .splits
            .iter()
            .filter_map(|s| s.header())
            .filter(|h| h.header.start.valid)
            .map(|h| Anchor {
                mono_us: h.header.start.mono_us,
                utc_ns: i128::from(h.header.start.unix_us) * 1000,
            })
            .collect();
        for split in &self.splits {
            if !matches!(split.kind, SplitKind::BoxLog(_)) {
                continue;
            }
            let Ok(input) = split.location.open() else {
                continue;
            };
            let syncs = LogReader::new(input, split.name()).only_record_type(type_code::RTC_SYNC);
            for item in syncs {
                if let LogItem::Record { record, .. } = item {
                    if let RecordKind::RtcSync(sync) = record.kind {
                        anchors.push(Anchor {
                            mono_us: record.t_us,
                            utc_ns: i128::from(sync.unix_us) * 1000,
                        });
                    }
                }
            }
        }
        ClockModel::new(anchors)
    }

    /// Every record of every split, timed and in log-time order (streamed: memory does not grow
    /// with the input). Problems come in-band as [`Record::Issue`].
    pub fn records(&self) -> SessionRecords {
        SessionRecords::new(self)
    }

    /// Semantic samples in log-time order (see [`crate::semantic`]).
    pub fn samples(&self) -> impl Iterator<Item = (u64, crate::semantic::Sample)> + '_ {
        let mut extractor = crate::semantic::Extractor::for_session(self);
        let mut buf = Vec::new();
        let mut records = self.records();
        std::iter::from_fn(move || loop {
            if let Some(s) = buf.pop() {
                return Some(s);
            }
            let timed = records.next()?;
            extractor.feed(&timed, &mut |s| buf.push((timed.time_ns, s)));
            buf.reverse();
        })
    }
}

fn open_box_split(split: &Split) -> Box<dyn Iterator<Item = LogItem>> {
    let name = split.name();
    match split.location.open() {
        Ok(input) => Box::new(LogReader::new(input, name)),
        Err(e) => Box::new(std::iter::once(LogItem::Issue(Issue::new(
            IssueKind::ReadError,
            name,
            e.to_string(),
        )))),
    }
}

/// A record of a session, with its time and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Timed {
    /// Log time: UTC nanoseconds since the Unix epoch.
    pub time_ns: u64,
    /// The box's monotonic time (µs since power-up); None for candump input.
    pub mono_us: Option<u64>,
    /// Index of the split in [`Session::splits`].
    pub split: usize,
    /// Byte offset in the split file of the block (or candump line) holding the record.
    pub offset: u64,
    pub record: Record,
}

impl Timestamped for Timed {
    fn time_ns(&self) -> u64 {
        self.time_ns
    }
    fn set_time_ns(&mut self, t: u64) {
        self.time_ns = t;
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum Record {
    /// A CAN frame (box log or candump).
    Can(HostFrame),
    /// Any other box record (never `RecordKind::Can`, and never `Dropped`: those become
    /// [`Record::Issue`] with [`IssueKind::DroppedRecords`]).
    Box(RecordKind),
    Issue(Box<Issue>),
}

impl Record {
    /// Short type name, for statistics: `can`, `engine_speed`, `issue`, ...
    pub fn type_name(&self) -> &'static str {
        match self {
            Record::Can(_) => "can",
            Record::Box(kind) => match kind {
                RecordKind::Can(_) => "can",
                RecordKind::CrankTooth(_) => "crank_tooth",
                RecordKind::EngineSpeed(_) => "engine_speed",
                RecordKind::Injection(_) => "injection",
                RecordKind::Ignition(_) => "ignition",
                RecordKind::Imu(_) => "imu",
                RecordKind::Battery(_) => "battery",
                RecordKind::RtcSync(_) => "rtc_sync",
                RecordKind::Event(_) => "event",
                RecordKind::Dropped(_) => "dropped",
            },
            Record::Issue(_) => "issue",
        }
    }
}

/// Unordered records of the splits, one after another.
struct SplitChain {
    splits: Vec<Split>,
    next_split: usize,
    current: Option<(usize, Box<dyn Iterator<Item = Timed>>)>,
    clock: ClockModel,
    /// Issues from grouping, emitted first.
    preface: std::vec::IntoIter<Issue>,
    last_time: u64,
}

impl SplitChain {
    fn open(&mut self, index: usize) -> Box<dyn Iterator<Item = Timed>> {
        let Some(split) = self.splits.get(index) else {
            return Box::new(std::iter::empty());
        };
        let name = split.name();
        match &split.kind {
            SplitKind::CanLog(format) => match split.location.open() {
                Ok(input) => {
                    let reader = mb_formats::FileReader::new(*format, input);
                    Box::new(reader.map(move |event| can_log_timed(event, index, &name)))
                }
                Err(e) => Box::new(std::iter::once(issue_at(
                    index,
                    Issue::new(IssueKind::ReadError, name, e.to_string()),
                ))),
            },
            SplitKind::BoxLog(_) | SplitKind::OrphanBoxLog => {
                let clock = self.clock.clone();
                let mut cursor = 0;
                Box::new(open_box_split(split).map(move |item| match item {
                    LogItem::Record { offset, record } => {
                        let time_ns = clock.utc_ns_near(record.t_us, &mut cursor);
                        let rec = match record.kind {
                            RecordKind::Can(c) => Record::Can(HostFrame::from(&c)),
                            RecordKind::Dropped(d) => Record::Issue(Box::new(
                                Issue::new(
                                    IssueKind::DroppedRecords,
                                    name.clone(),
                                    format!("the box dropped records ({} in this file)", d.total),
                                )
                                .at(offset)
                                .count(u64::from(d.since_last)),
                            )),
                            other => Record::Box(other),
                        };
                        Timed {
                            time_ns,
                            mono_us: Some(record.t_us),
                            split: index,
                            offset,
                            record: rec,
                        }
                    }
                    LogItem::Issue(issue) => Timed {
                        time_ns: 0,
                        mono_us: None,
                        split: index,
                        offset: issue.offset.unwrap_or(0),
                        record: Record::Issue(Box::new(issue)),
                    },
                }))
            }
        }
    }
}

/// A CAN log's frame or issue as a timed record of split `index`.
fn can_log_timed(event: mb_formats::Event, index: usize, name: &str) -> Timed {
    match event {
        mb_formats::Event::Frame(f) => Timed {
            time_ns: f.time_ns,
            mono_us: None,
            split: index,
            offset: f.offset,
            record: Record::Can(f.frame),
        },
        mb_formats::Event::Issue(e) => {
            // Text formats lose a line; binary ones an object or container.
            let (kind, what) = match e.line {
                Some(line) => (IssueKind::BadLine, format!("line {line}: {}", e.reason)),
                None => (IssueKind::BadBlock, e.reason.into_owned()),
            };
            Timed {
                time_ns: 0,
                mono_us: None,
                split: index,
                offset: e.offset,
                record: Record::Issue(Box::new(Issue::new(kind, name, what).at(e.offset))),
            }
        }
    }
}

fn issue_at(split: usize, issue: Issue) -> Timed {
    Timed {
        time_ns: 0,
        mono_us: None,
        split,
        offset: issue.offset.unwrap_or(0),
        record: Record::Issue(Box::new(issue)),
    }
}

impl Iterator for SplitChain {
    type Item = Timed;

    fn next(&mut self) -> Option<Timed> {
        if let Some(issue) = self.preface.next() {
            return Some(issue_at(0, issue).with_time(self.last_time));
        }
        loop {
            if let Some((_, it)) = &mut self.current {
                if let Some(mut timed) = it.next() {
                    // Issues have no time of their own: they happen "now" in the stream.
                    if matches!(timed.record, Record::Issue(_)) && timed.mono_us.is_none() {
                        timed.time_ns = self.last_time;
                    } else {
                        self.last_time = timed.time_ns;
                    }
                    return Some(timed);
                }
            }
            let index = self.next_split;
            if index >= self.splits.len() {
                return None;
            }
            self.next_split += 1;
            let it = self.open(index);
            self.current = Some((index, it));
        }
    }
}

impl Timed {
    fn with_time(mut self, t: u64) -> Self {
        self.time_ns = t;
        self
    }
}

/// The ordered record stream of a session.
pub struct SessionRecords {
    inner: Reorder<SplitChain>,
    clock: ClockModel,
}

impl SessionRecords {
    fn new(session: &Session) -> Self {
        let clock = session.clock();
        let mut preface = session.issues.clone();
        for step in clock.steps() {
            let file = session.splits.first().map(|s| s.name()).unwrap_or_default();
            preface.push(Issue::new(
                IssueKind::ClockStep,
                file,
                format!(
                    "RTC stepped by {:.3} s at monotonic {:.3} s; earlier times use the later RTC",
                    step.step_ns as f64 / 1e9,
                    step.mono_us as f64 / 1e6
                ),
            ));
        }
        if clock.anchors().is_empty() && !session.is_candump() {
            let file = session.splits.first().map(|s| s.name()).unwrap_or_default();
            preface.push(Issue::new(
                IssueKind::ClockStep,
                file,
                "no valid RTC time in this session: log times are time since box power-up",
            ));
        }
        let first_time = session
            .splits
            .first()
            .and_then(|s| s.header())
            .map(|h| clock.utc_ns(h.header.start.mono_us))
            .or(session.start_ns())
            .unwrap_or(0);
        let chain = SplitChain {
            splits: session.splits.clone(),
            next_split: 0,
            current: None,
            clock: clock.clone(),
            preface: preface.into_iter(),
            last_time: first_time,
        };
        Self {
            inner: Reorder::with_window(
                chain,
                crate::reorder::DEFAULT_WINDOW_NS,
                crate::reorder::DEFAULT_MAX_LEN,
            ),
            clock,
        }
    }

    pub fn clock(&self) -> &ClockModel {
        &self.clock
    }

    /// Records whose time had to be clamped (later than the reorder window).
    pub fn late(&self) -> u64 {
        self.inner.late()
    }
}

impl Iterator for SessionRecords {
    type Item = Timed;

    fn next(&mut self) -> Option<Timed> {
        self.inner.next()
    }
}
