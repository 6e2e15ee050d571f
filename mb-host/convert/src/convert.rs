//! `mb-host convert`: rides to MCAP.
//!
//! Order: each session's records come out of `mb-rides` in log-time order (a bounded reorder
//! window, see `mb_rides::reorder`); several sessions in one file are k-way merged
//! (`mb_rides::reorder::Merge`), so the output is in log-time order while memory stays
//! O(window + sessions), never O(input).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter, IsTerminal};
use std::path::{Path, PathBuf};

use crate::dashboard::Dashboard;
use crate::encoding::{ChannelSchema, Codec, Encoding};
use crate::mcap_out::McapWriter;

use mb_rides::decode::{self, DBC_TEXT};
use mb_rides::reorder::{Merge, Timestamped};
use mb_rides::semantic::{Extractor, Sample};
use mb_rides::session::SessionRecords;
use mb_rides::{
    discover, DiscoverError, Issue, Outcome, Record, Rides, Session, SessionKey, Timed,
};

use crate::topics;

/// Target uncompressed chunk size (the `mcap` crate writer's default, 1 MiB).
pub const DEFAULT_CHUNK_SIZE: u64 = 1024 * 1024;

/// zstd level for `compression_level` (0 = zstd's default, 3).
pub fn zstd_level(compression_level: u32) -> i32 {
    if compression_level == 0 {
        3
    } else {
        i32::try_from(compression_level).unwrap_or(22).min(22)
    }
}

/// Whether chunks are compressed on a worker thread: `Some(0)` = on the converting thread;
/// otherwise a worker when the machine has more than one core.
fn compression_worker(threads: Option<u32>) -> bool {
    match threads {
        Some(0) => false,
        Some(_) => true,
        None => std::thread::available_parallelism().is_ok_and(|n| n.get() > 1),
    }
}

#[derive(Debug, Clone)]
pub struct ConvertOptions {
    /// Output file; with `per_session`, a directory.
    pub output: PathBuf,
    pub per_session: bool,
    /// Show a progress bar (only drawn when stderr is a terminal).
    pub progress: bool,
    /// zstd level; 0 = zstd's default (3).
    pub compression_level: u32,
    /// zstd threads: `Some(0)` = compress on the calling thread; any other value = one worker
    /// thread that compresses a chunk while the next one fills; None = a worker when the machine
    /// has more than one core.
    pub compression_threads: Option<u32>,
    /// Target uncompressed chunk size.
    pub chunk_size: u64,
    /// Message encoding of every channel.
    pub encoding: Encoding,
    /// Write `/hmi/dashboard`, the HMI's screen rendered from the logged frames.
    pub dashboard: bool,
}

impl ConvertOptions {
    pub fn new(output: impl Into<PathBuf>) -> Self {
        Self {
            output: output.into(),
            per_session: false,
            progress: true,
            compression_level: 0,
            compression_threads: None,
            chunk_size: DEFAULT_CHUNK_SIZE,
            encoding: Encoding::Json,
            dashboard: true,
        }
    }
}

/// What a conversion did.
#[derive(Debug, Clone, Default)]
pub struct ConvertSummary {
    pub outputs: Vec<PathBuf>,
    pub sessions: usize,
    pub input_bytes: u64,
    pub records: u64,
    pub messages: u64,
    pub messages_per_topic: BTreeMap<String, u64>,
    /// Every problem found, in stream order.
    pub issues: Vec<Issue>,
    /// Uncompressed bytes of all message payloads written (for the benchmark's zstd floor).
    pub message_bytes: u64,
    /// The MCAP writer's totals (summed over the output files).
    pub writer: crate::mcap_out::Stats,
}

impl ConvertSummary {
    pub fn data_loss(&self) -> bool {
        self.issues.iter().any(|i| i.kind.is_data_loss())
    }

    /// [`Outcome::DataLost`] when input data was lost (the output holds everything that was
    /// intact), else [`Outcome::Complete`].
    pub fn outcome(&self) -> Outcome {
        Outcome::from_issues(&self.issues)
    }
}

/// Why `convert`, `inspect` or `export` failed: nothing (or nothing trustworthy) was written.
/// Every variant names the input or output file; the underlying error is the `source()`.
#[derive(Debug, thiserror::Error)]
pub enum ConvertError {
    /// An input is missing, unreadable or not a log.
    #[error(transparent)]
    Discover(#[from] DiscoverError),
    /// The output could not be created or written.
    #[error("writing {}", path.display())]
    Output {
        path: PathBuf,
        #[source]
        error: io::Error,
    },
    /// The MCAP writer failed.
    #[error("{}: writing MCAP", path.display())]
    Mcap {
        path: PathBuf,
        #[source]
        error: mcap::McapError,
    },
    /// The inspect report could not be encoded as JSON.
    #[error("encoding the inspect report as JSON")]
    Json(#[source] serde_json::Error),
}

/// Converts the inputs. `on_issue` sees every problem as it is found (the CLI prints them).
pub fn convert<P: AsRef<Path>>(
    inputs: &[P],
    options: &ConvertOptions,
    on_issue: &mut dyn FnMut(&Issue),
) -> Result<ConvertSummary, ConvertError> {
    let rides = discover(inputs)?;
    convert_rides(&rides, options, on_issue)
}

/// Converts already discovered rides.
pub fn convert_rides(
    rides: &Rides,
    options: &ConvertOptions,
    on_issue: &mut dyn FnMut(&Issue),
) -> Result<ConvertSummary, ConvertError> {
    convert_rides_tapped(rides, options, on_issue, &mut |_| {})
}

/// As [`convert_rides`], and `tap` sees every message as written (the benchmark compresses
/// the same bytes with zstd alone, and replays them into a bare MCAP writer).
pub fn convert_rides_tapped(
    rides: &Rides,
    options: &ConvertOptions,
    on_issue: &mut dyn FnMut(&Issue),
    tap: &mut dyn FnMut(&Tapped),
) -> Result<ConvertSummary, ConvertError> {
    let mut summary = ConvertSummary {
        sessions: rides.sessions.len(),
        ..Default::default()
    };
    let progress = Progress::new(
        options.progress,
        rides.sessions.iter().map(Session::size).sum(),
    );
    let mut report = |issue: &Issue, summary: &mut ConvertSummary| {
        progress.suspend(|| on_issue(issue));
        summary.issues.push(issue.clone());
    };
    for file in output_files(rides, options)? {
        write_file(&file, options, &mut summary, &progress, &mut report, tap)?;
    }
    progress.finish();
    Ok(summary)
}

/// `box-00c0ffee00000001-s7.mcap`, `x250-candump.mcap`.
pub fn session_file_name(session: &Session) -> String {
    match &session.key {
        SessionKey::Box { device_id, session } => format!("box-{device_id:016x}-s{session}.mcap"),
        SessionKey::Orphan { file } | SessionKey::Candump { file } => {
            let stem = Path::new(file)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "session".into());
            let clean: String = stem
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            format!("{clean}.mcap")
        }
    }
}

/// One written message, as the tap of [`convert_rides_tapped`] sees it.
pub struct Tapped<'a> {
    pub channel: u16,
    pub topic: &'a str,
    pub log_time: u64,
    pub data: &'a [u8],
}

/// One MCAP file to write: its path, its sessions, and where its input starts in the
/// progress bar's count of input bytes.
struct OutputFile<'a> {
    path: PathBuf,
    sessions: &'a [Session],
    progress_base: u64,
}

/// The files of a conversion: one for all sessions, or (`per_session`) one per session in the
/// output directory, which is created.
fn output_files<'a>(
    rides: &'a Rides,
    options: &ConvertOptions,
) -> Result<Vec<OutputFile<'a>>, ConvertError> {
    if !options.per_session {
        return Ok(vec![OutputFile {
            path: options.output.clone(),
            sessions: &rides.sessions,
            progress_base: 0,
        }]);
    }
    std::fs::create_dir_all(&options.output).map_err(|error| ConvertError::Output {
        path: options.output.clone(),
        error,
    })?;
    let bases = running_starts(0, rides.sessions.iter().map(Session::size));
    Ok(rides
        .sessions
        .iter()
        .zip(bases)
        .map(|(session, progress_base)| OutputFile {
            path: options.output.join(session_file_name(session)),
            sessions: std::slice::from_ref(session),
            progress_base,
        })
        .collect())
}

/// Where each of consecutive pieces of the given sizes starts, counting from `start`.
fn running_starts(start: u64, sizes: impl Iterator<Item = u64>) -> Vec<u64> {
    sizes
        .scan(start, |next, size| {
            let at = *next;
            *next += size;
            Some(at)
        })
        .collect()
}

/// A record of session `session` (for merging sessions).
struct Tagged {
    session: usize,
    timed: Timed,
}

impl Timestamped for Tagged {
    fn time_ns(&self) -> u64 {
        self.timed.time_ns
    }
    fn set_time_ns(&mut self, t: u64) {
        self.timed.time_ns = t;
    }
}

struct TaggedRecords {
    session: usize,
    inner: SessionRecords,
}

impl Iterator for TaggedRecords {
    type Item = Tagged;
    fn next(&mut self) -> Option<Tagged> {
        self.inner.next().map(|timed| Tagged {
            session: self.session,
            timed,
        })
    }
}

/// MCAP writer failures on `path`, as [`ConvertError::Mcap`].
fn mcap_error(path: &Path) -> impl Fn(io::Error) -> ConvertError + '_ {
    move |error| ConvertError::Mcap {
        path: path.to_path_buf(),
        error: error.into(),
    }
}

/// Writes one MCAP file: header records, then every record, then the driving-mode metadata.
fn write_file(
    file: &OutputFile,
    options: &ConvertOptions,
    summary: &mut ConvertSummary,
    progress: &Progress,
    report: &mut dyn FnMut(&Issue, &mut ConvertSummary),
    tap: &mut dyn FnMut(&Tapped),
) -> Result<(), ConvertError> {
    let mcap_err = mcap_error(&file.path);
    let mut out = McapOut::new(open_mcap(&file.path, options)?, options.encoding, tap);
    write_header(&mut out.writer, file.sessions).map_err(&mcap_err)?;
    let modes = write_records(&mut out, file, options.dashboard, progress, summary, report)
        .map_err(&mcap_err)?;
    write_mode_metadata(&mut out.writer, &modes).map_err(&mcap_err)?;
    out.finish(summary).map_err(&mcap_err)?;
    summary.input_bytes += file.sessions.iter().map(Session::size).sum::<u64>();
    summary.outputs.push(file.path.clone());
    Ok(())
}

/// Creates the file and starts an MCAP writer on it.
fn open_mcap(
    path: &Path,
    options: &ConvertOptions,
) -> Result<McapWriter<BufWriter<File>>, ConvertError> {
    let file = File::create(path).map_err(|error| ConvertError::Output {
        path: path.to_path_buf(),
        error,
    })?;
    McapWriter::new(
        BufWriter::with_capacity(1 << 20, file),
        "",
        concat!("mb-convert ", env!("CARGO_PKG_VERSION")),
        options.chunk_size,
        zstd_level(options.compression_level),
        compression_worker(options.compression_threads),
    )
    .map_err(mcap_error(path))
}

/// What comes before the records: each session's metadata, the DBC, and each distinct config
/// text of a session's splits, as attachments.
fn write_header<W: io::Write>(writer: &mut McapWriter<W>, sessions: &[Session]) -> io::Result<()> {
    for (i, session) in sessions.iter().enumerate() {
        write_session_metadata(writer, i, sessions.len(), session)?;
    }
    let first_time = sessions
        .iter()
        .filter_map(|s| s.start_ns())
        .min()
        .unwrap_or(0);
    writer.attach(
        first_time,
        first_time,
        "scooter.dbc",
        "text/x-dbc",
        DBC_TEXT.as_bytes(),
    )?;
    for (i, session) in sessions.iter().enumerate() {
        let mut seen: Vec<&str> = Vec::new();
        for split in &session.splits {
            let Some(header) = split.header() else {
                continue;
            };
            if seen.contains(&header.config.as_str()) {
                continue;
            }
            seen.push(&header.config);
            let name = if sessions.len() == 1 && seen.len() == 1 {
                "config.txt".to_string()
            } else {
                format!("session{i}/split{}/config.txt", header.header.split)
            };
            let t = split.start_ns.unwrap_or(first_time);
            writer.attach(t, t, &name, "text/plain", header.config.as_bytes())?;
        }
    }
    Ok(())
}

/// Records between two progress bar updates.
const PROGRESS_EVERY: usize = 8192;

/// Every record of the file's sessions, merged in log-time order: each CAN frame raw and
/// decoded, the semantic samples; issues go to `report`. Returns each session's mode tally.
fn write_records(
    out: &mut McapOut,
    file: &OutputFile,
    dashboard: bool,
    progress: &Progress,
    summary: &mut ConvertSummary,
    report: &mut dyn FnMut(&Issue, &mut ConvertSummary),
) -> io::Result<Vec<ModeTally>> {
    let sessions = file.sessions;
    let positions = ProgressMap::new(file);
    let mut extractors: Vec<Extractor> = sessions.iter().map(Extractor::for_session).collect();
    let mut modes: Vec<ModeTally> = vec![ModeTally::default(); sessions.len()];
    let mut dashboards: Vec<Dashboard> = match dashboard {
        true => sessions.iter().map(|_| Dashboard::default()).collect(),
        false => Vec::new(),
    };
    let streams: Vec<TaggedRecords> = sessions
        .iter()
        .enumerate()
        .map(|(session, s)| TaggedRecords {
            session,
            inner: s.records(),
        })
        .collect();
    let mut samples: Vec<Sample> = Vec::with_capacity(4);
    for (n, Tagged { session, timed }) in Merge::new(streams).enumerate() {
        if (n + 1) % PROGRESS_EVERY == 0 {
            progress.set(positions.at(session, timed.split, timed.offset));
        }
        summary.records += 1;
        let t = timed.time_ns;
        let Some(extractor) = extractors.get_mut(session) else {
            continue;
        };
        samples.clear();
        match &timed.record {
            Record::Can(frame) => {
                out.can_raw(t, frame)?;
                if let Some(d) = dashboards.get_mut(session) {
                    out.dashboard(t, d, frame)?;
                }
                if let Some(msg) = decode::decode(frame) {
                    out.can_message(t, &msg)?;
                    extractor.feed_message(&msg, &mut |s| samples.push(s));
                }
            }
            Record::Issue(issue) => {
                report(issue, summary);
                extractor.feed_record(&timed.record, &mut |s| samples.push(s));
            }
            Record::Box(_) => extractor.feed_record(&timed.record, &mut |s| samples.push(s)),
        }
        for sample in &samples {
            if let (Sample::EcuState(state), Some(tally)) = (sample, modes.get_mut(session)) {
                tally.see(t, state.mode);
            }
            out.sample(t, sample)?;
        }
    }
    Ok(modes)
}

/// Where a record lands in the progress bar's count of input bytes: its session's start, its
/// split's start in the session, its offset in the split.
struct ProgressMap {
    sessions: Vec<u64>,
    splits: Vec<Vec<u64>>,
}

impl ProgressMap {
    fn new(file: &OutputFile) -> Self {
        Self {
            sessions: running_starts(file.progress_base, file.sessions.iter().map(Session::size)),
            splits: file
                .sessions
                .iter()
                .map(|s| running_starts(0, s.splits.iter().map(|split| split.size)))
                .collect(),
        }
    }

    fn at(&self, session: usize, split: usize, offset: u64) -> u64 {
        let session_start = self.sessions.get(session).copied().unwrap_or(0);
        let split_start = self
            .splits
            .get(session)
            .and_then(|s| s.get(split))
            .copied()
            .unwrap_or(0);
        session_start + split_start + offset
    }
}

/// One `mode` metadata record per session (see [`ModeTally::fields`]).
fn write_mode_metadata<W: io::Write>(
    writer: &mut McapWriter<W>,
    modes: &[ModeTally],
) -> io::Result<()> {
    for (i, tally) in modes.iter().enumerate() {
        writer.metadata(&metadata_name("mode", i, modes.len()), &tally.fields().0)?;
    }
    Ok(())
}

fn metadata_name(kind: &str, index: usize, sessions: usize) -> String {
    if sessions == 1 {
        kind.to_string()
    } else {
        format!("{kind}/session{index}")
    }
}

/// The fields of one metadata record.
#[derive(Debug, Default)]
struct Fields(BTreeMap<String, String>);

impl Fields {
    fn put(&mut self, key: &str, value: impl std::fmt::Display) {
        self.0.insert(key.to_string(), value.to_string());
    }
}

/// Time spent in each driving mode (from `/ecu/state`), for the `mode` metadata record.
#[derive(Debug, Clone, Default)]
struct ModeTally {
    first: Option<String>,
    last: Option<(u64, &'static str)>,
    durations_ns: BTreeMap<&'static str, u64>,
    changes: u64,
}

impl ModeTally {
    fn see(&mut self, t: u64, mode: &'static str) {
        if self.first.is_none() {
            self.first = Some(mode.to_string());
        }
        if let Some((t0, m0)) = self.last {
            *self.durations_ns.entry(m0).or_default() += t.saturating_sub(t0);
            if m0 != mode {
                self.changes += 1;
            }
        }
        self.last = Some((t, mode));
    }

    /// `<mode>_s` (seconds in each mode), `initial` (the first mode seen) and `changes`.
    fn fields(&self) -> Fields {
        let mut f = Fields::default();
        for (mode, ns) in &self.durations_ns {
            f.put(
                &format!("{mode}_s"),
                format_args!("{:.3}", *ns as f64 / 1e9),
            );
        }
        if let Some(first) = &self.first {
            f.put("initial", first);
        }
        f.put("changes", self.changes);
        f
    }
}

fn write_session_metadata<W: io::Write>(
    writer: &mut McapWriter<W>,
    index: usize,
    sessions: usize,
    session: &Session,
) -> io::Result<()> {
    let n = |kind: &str| metadata_name(kind, index, sessions);
    let mut s = Fields::default();
    s.put("name", session.name());
    s.put("splits", session.splits.len());
    let files: Vec<String> = session.splits.iter().map(|sp| sp.name()).collect();
    s.put("files", files.join("\n"));
    if let Some(t) = session.start_ns() {
        s.put("start_unix_ns", t);
    }
    match &session.key {
        SessionKey::Box { device_id, session } => {
            s.put("device_id", format_args!("{device_id:016x}"));
            s.put("session", session);
        }
        SessionKey::Candump { .. } => s.put("source", "candump"),
        SessionKey::Orphan { .. } => s.put("source", "box log with unreadable header"),
    }
    writer.metadata(&n("session"), &s.0)?;
    for split in &session.splits {
        let mut m = Fields::default();
        m.put("file", split.name());
        m.put("size", split.size);
        if let Some(h) = split.header() {
            m.put("split", h.header.split);
            m.put("start_unix_us", h.header.start.unix_us);
            m.put("start_mono_us", h.header.start.mono_us);
            m.put("rtc_valid", h.header.start.valid);
            m.put("config_intact", h.config_intact);
            m.put("format_minor", h.header.format_minor);
        }
        writer.metadata(&format!("{}/split", n("session")), &m.0)?;
    }
    if let Some(h) = session.file_header() {
        let fw = h.firmware;
        let mut d = Fields::default();
        d.put("device_id", format_args!("{:016x}", h.device_id));
        d.put(
            "firmware",
            format_args!("{}.{}.{}", fw.major, fw.minor, fw.patch),
        );
        d.put("firmware_build", format_args!("{:08x}", fw.build));
        writer.metadata(&n("device"), &d.0)?;
        let mut c = Fields::default();
        for (key, value) in crate::inspect::calibration_map(&h.calibration) {
            c.put(key, value);
        }
        writer.metadata(&n("calibration"), &c.0)?;
    }
    Ok(())
}

/// The MCAP writer with lazily created channels and per-channel sequence numbers.
struct McapOut<'t> {
    writer: McapWriter<BufWriter<File>>,
    encoding: Encoding,
    tap: &'t mut dyn FnMut(&Tapped),
    /// Channel per fixed topic, by position in `topics::FIXED` (0 = not yet created).
    fixed: [u16; topics::FIXED.len()],
    /// Channel and encoding layout by DBC message id (a vector: ids are 11-bit, and a lookup
    /// per frame is on the hot path).
    can: Vec<Option<(u16, std::rc::Rc<topics::CanLayout>)>>,
    sequences: Vec<u32>,
    /// Codec per channel id.
    codecs: Vec<Codec>,
    /// Messages and topic per channel id.
    counts: Vec<u64>,
    topics: Vec<String>,
    messages: u64,
    message_bytes: u64,
}

impl<'t> McapOut<'t> {
    fn new(
        writer: McapWriter<BufWriter<File>>,
        encoding: Encoding,
        tap: &'t mut dyn FnMut(&Tapped),
    ) -> Self {
        Self {
            writer,
            encoding,
            tap,
            fixed: [0; topics::FIXED.len()],
            can: Vec::new(),
            sequences: Vec::new(),
            codecs: Vec::new(),
            counts: Vec::new(),
            topics: Vec::new(),
            messages: 0,
            message_bytes: 0,
        }
    }

    /// Ends the file and adds its totals to `summary`.
    fn finish(self, summary: &mut ConvertSummary) -> io::Result<()> {
        let (stats, _) = self.writer.finish()?;
        summary.writer.add(&stats);
        summary.messages += self.messages;
        summary.message_bytes += self.message_bytes;
        for (topic, count) in self.topics.iter().zip(&self.counts) {
            if *count > 0 {
                *summary.messages_per_topic.entry(topic.clone()).or_default() += count;
            }
        }
        Ok(())
    }

    fn add_channel(
        &mut self,
        topic: &str,
        schema: Result<ChannelSchema, crate::protobuf::ProtoError>,
    ) -> io::Result<u16> {
        let schema = schema.map_err(|e| io::Error::other(format!("{topic}: {e}")))?;
        let encoding = schema.encoding;
        let schema_id =
            self.writer
                .add_schema(&schema.name, encoding.schema_encoding(), &schema.data)?;
        let id = self.writer.add_channel(
            schema_id,
            topic,
            encoding.message_encoding(),
            &BTreeMap::new(),
        )?;
        let idx = usize::from(id);
        if self.topics.len() <= idx {
            self.topics.resize(idx + 1, String::new());
            self.counts.resize(idx + 1, 0);
            self.sequences.resize(idx + 1, 0);
            self.codecs.resize(idx + 1, Codec::Json);
        }
        if let Some(c) = self.codecs.get_mut(idx) {
            *c = schema.codec;
        }
        if let Some(t) = self.topics.get_mut(idx) {
            *t = topic.to_string();
        }
        Ok(id)
    }

    fn fixed_channel(&mut self, topic: &'static str) -> io::Result<u16> {
        let slot = topics::FIXED.iter().position(|&t| t == topic);
        if let Some(&id) = slot.and_then(|i| self.fixed.get(i)) {
            if id != 0 {
                return Ok(id);
            }
        }
        let schema = ChannelSchema::fixed(self.encoding, topic)
            .unwrap_or_else(|| ChannelSchema::new(self.encoding, "", &serde_json::json!({})));
        let id = self.add_channel(topic, schema)?;
        if let Some(s) = slot.and_then(|i| self.fixed.get_mut(i)) {
            *s = id;
        }
        Ok(id)
    }

    /// Writes a message on `channel` whose payload `encode` appends with the channel's codec.
    fn emit(
        &mut self,
        channel: u16,
        time_ns: u64,
        encode: impl FnOnce(&Codec, &mut Vec<u8>),
    ) -> io::Result<()> {
        let idx = usize::from(channel);
        let codec = self.codecs.get(idx).unwrap_or(&Codec::Json);
        let sequence = match self.sequences.get_mut(idx) {
            Some(s) => {
                let seq = *s;
                *s = s.wrapping_add(1);
                seq
            }
            None => 0,
        };
        let data = self
            .writer
            .message(channel, sequence, time_ns, time_ns, |b| encode(codec, b))?;
        (self.tap)(&Tapped {
            channel,
            topic: self.topics.get(idx).map_or("", |t| t.as_str()),
            log_time: time_ns,
            data,
        });
        self.messages += 1;
        self.message_bytes += data.len() as u64;
        if let Some(c) = self.counts.get_mut(idx) {
            *c += 1;
        }
        Ok(())
    }

    fn can_raw(&mut self, t: u64, frame: &mb_rides::HostFrame) -> io::Result<()> {
        let channel = self.fixed_channel(topics::CAN_RAW)?;
        self.emit(channel, t, |c, b| c.can_raw(b, frame))
    }

    /// Feeds a frame to the session's dashboard and writes the image that is due.
    fn dashboard(
        &mut self,
        t: u64,
        dashboard: &mut Dashboard,
        frame: &mb_rides::HostFrame,
    ) -> io::Result<()> {
        let Some(png) = dashboard.on_host_frame(t, frame) else {
            return Ok(());
        };
        let channel = self.fixed_channel(topics::HMI_DASHBOARD)?;
        let image = topics::messages::CompressedImage::dashboard(t, &png);
        self.emit(channel, t, |c, b| c.message(b, &image))
    }

    fn can_message(&mut self, t: u64, msg: &mb_rides::decode::DecodedMessage) -> io::Result<()> {
        let slot = usize::from(msg.spec.id);
        if self.can.get(slot).is_none_or(|c| c.is_none()) {
            let schema = ChannelSchema::can_message(self.encoding, msg.spec);
            let id = self.add_channel(&topics::can_message_topic(msg.spec), schema)?;
            if self.can.len() <= slot {
                self.can.resize(slot + 1, None);
            }
            self.can[slot] = Some((id, std::rc::Rc::new(topics::CanLayout::new(msg.spec))));
        }
        let Some(Some((channel, layout))) = self.can.get(slot) else {
            return Ok(());
        };
        let (channel, layout) = (*channel, std::rc::Rc::clone(layout));
        self.emit(channel, t, |c, b| c.can_message(b, &layout, msg))
    }

    fn sample(&mut self, t: u64, sample: &Sample) -> io::Result<()> {
        let channel = self.fixed_channel(topics::sample_topic(sample))?;
        self.emit(channel, t, |c, b| {
            c.sample(b, t, sample);
        })?;
        if let Sample::Attitude(a) = sample {
            let channel = self.fixed_channel(topics::IMU_EULER)?;
            self.emit(channel, t, |c, b| c.euler(b, a))?;
        }
        Ok(())
    }
}

/// A progress bar on stderr when it is a terminal; nothing otherwise.
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    pub fn new(wanted: bool, total_bytes: u64) -> Self {
        let bar = (wanted && io::stderr().is_terminal()).then(|| {
            let bar = indicatif::ProgressBar::new(total_bytes);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] [{wide_bar}] {bytes}/{total_bytes} ({bytes_per_sec}, {eta})",
            ) {
                bar.set_style(style);
            }
            bar
        });
        Self { bar }
    }

    pub fn set(&self, pos: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(pos);
        }
    }

    /// Runs `f` (which prints to stderr) without tearing the bar.
    pub fn suspend<R>(&self, f: impl FnOnce() -> R) -> R {
        match &self.bar {
            Some(bar) => bar.suspend(f),
            None => f(),
        }
    }

    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
