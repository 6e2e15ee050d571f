//! Input discovery: any mix of files, folders and SD-card images, recognised by content
//! (never by name): box-log block magic, an MBR with a FAT partition, or a CAN log of another
//! tool (candump, Vector ASC/BLF, PEAK TRC, GVRET CSV: [`mb_formats::Format::detect`]).

use std::collections::BTreeMap;
use std::fs;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

use crate::boxlog::{self, read_header};
use mb_formats::Format;

use crate::card::{self, Location};
use crate::issue::{Issue, IssueKind};
use crate::session::{Session, SessionKey, Split, SplitKind};

/// Bytes read from the start of a file to recognise it.
const SNIFF_LEN: usize = 4096;
/// Folder depth we descend into.
const MAX_DEPTH: usize = 16;

/// What content sniffing found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContentKind {
    BoxLog,
    CanLog(Format),
    CardImage,
    Other,
}

/// Recognises a file from its first bytes.
pub fn sniff(head: &[u8]) -> ContentKind {
    if boxlog::looks_like_box_log(head) {
        ContentKind::BoxLog
    } else if card::looks_like_card_image(head) {
        ContentKind::CardImage
    } else if let Some(format) = Format::detect(head) {
        ContentKind::CanLog(format)
    } else {
        ContentKind::Other
    }
}

/// Everything found in the inputs.
#[derive(Debug, Clone, Default)]
pub struct Rides {
    /// Sessions ordered by start time.
    pub sessions: Vec<Session>,
    /// Files inside folders or images that are not logs (card config, other files); not errors.
    pub skipped: Vec<Issue>,
}

impl Rides {
    pub fn is_empty(&self) -> bool {
        self.sessions.is_empty()
    }
}

/// Why discovery failed as a whole. Every variant names the input.
#[derive(Debug, thiserror::Error)]
pub enum DiscoverError {
    /// An input path could not be read.
    #[error("reading {}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        error: io::Error,
    },
    /// A file named on the command line is not a log, CAN log or card image.
    #[error(
        "{}: not a measurement-box log, CAN log (candump, ASC, BLF, TRC, GVRET CSV) or SD-card \
         image ({what})",
        path.display()
    )]
    NotALog { path: PathBuf, what: String },
    /// Nothing loadable in the inputs.
    #[error("no logs found in {}", list_paths(inputs))]
    NothingFound { inputs: Vec<PathBuf> },
}

fn list_paths(paths: &[PathBuf]) -> String {
    let list: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    list.join(", ")
}

/// Finds every log in the inputs and groups splits into sessions.
///
/// A file named directly must be a log, a CAN log file or a card image (else
/// [`DiscoverError::NotALog`]); inside folders and images other files are skipped and listed in
/// [`Rides::skipped`].
pub fn discover<P: AsRef<Path>>(inputs: &[P]) -> Result<Rides, DiscoverError> {
    let mut found = Found::default();
    for input in inputs {
        let path = input.as_ref();
        let meta = fs::metadata(path).map_err(|error| DiscoverError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        if meta.is_dir() {
            walk_dir(path, 0, &mut found)?;
        } else {
            let head = read_head(path).map_err(|error| DiscoverError::Io {
                path: path.to_path_buf(),
                error,
            })?;
            let kind = sniff(&head);
            if kind == ContentKind::Other {
                return Err(DiscoverError::NotALog {
                    path: path.to_path_buf(),
                    what: describe(&head),
                });
            }
            add_file(path, kind, meta.len(), &head, &mut found);
        }
    }
    let rides = found.into_rides();
    if rides.sessions.is_empty() {
        return Err(DiscoverError::NothingFound {
            inputs: inputs.iter().map(|p| p.as_ref().to_path_buf()).collect(),
        });
    }
    Ok(rides)
}

/// A few words about what a non-log file looks like, for the error message.
fn describe(head: &[u8]) -> String {
    if head.is_empty() {
        "empty file".into()
    } else if head.iter().all(|&b| b == 0) {
        "only zero bytes".into()
    } else if std::str::from_utf8(head).is_ok() {
        "text that is not a known CAN log format".into()
    } else {
        "unrecognised binary data".into()
    }
}

fn read_head(path: &Path) -> io::Result<Vec<u8>> {
    let mut head = Vec::with_capacity(SNIFF_LEN);
    fs::File::open(path)?
        .take(SNIFF_LEN as u64)
        .read_to_end(&mut head)?;
    Ok(head)
}

fn walk_dir(dir: &Path, depth: usize, found: &mut Found) -> Result<(), DiscoverError> {
    let io_err = |error| DiscoverError::Io {
        path: dir.to_path_buf(),
        error,
    };
    let mut entries: Vec<PathBuf> = fs::read_dir(dir)
        .map_err(io_err)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    for path in entries {
        let Ok(meta) = fs::metadata(&path) else {
            continue;
        };
        if meta.is_dir() {
            if depth < MAX_DEPTH {
                walk_dir(&path, depth + 1, found)?;
            }
            continue;
        }
        match read_head(&path) {
            Ok(head) => {
                let kind = sniff(&head);
                if kind == ContentKind::Other {
                    found.skip(Location::Path(path), meta.len(), &head);
                } else {
                    add_file(&path, kind, meta.len(), &head, found);
                }
            }
            Err(e) => found.skipped.push(Issue::new(
                IssueKind::ReadError,
                path.display().to_string(),
                e.to_string(),
            )),
        }
    }
    Ok(())
}

fn add_file(path: &Path, kind: ContentKind, size: u64, head: &[u8], found: &mut Found) {
    match kind {
        ContentKind::CardImage => add_image(path, found),
        ContentKind::Other => {}
        _ => found.add(Location::Path(path.to_path_buf()), kind, size, head),
    }
}

fn add_image(image: &Path, found: &mut Found) {
    let entries = match card::list_files(image) {
        Ok(e) => e,
        Err(e) => {
            found.skipped.push(Issue::new(
                IssueKind::ReadError,
                image.display().to_string(),
                format!("card image unreadable: {e}"),
            ));
            return;
        }
    };
    for entry in entries {
        let location = Location::InImage {
            image: image.to_path_buf(),
            entry: entry.clone(),
        };
        let head = location.open().and_then(|f| {
            let mut head = Vec::with_capacity(SNIFF_LEN);
            f.take(SNIFF_LEN as u64).read_to_end(&mut head)?;
            Ok(head)
        });
        match head {
            Ok(head) => {
                let kind = sniff(&head);
                match kind {
                    // An image inside an image is not followed.
                    ContentKind::Other | ContentKind::CardImage => {
                        found.skip(location, u64::from(entry.size), &head)
                    }
                    _ => found.add(location, kind, u64::from(entry.size), &head),
                }
            }
            Err(e) => found.skipped.push(Issue::new(
                IssueKind::ReadError,
                location.display(),
                e.to_string(),
            )),
        }
    }
}

#[derive(Default)]
struct Found {
    groups: BTreeMap<SessionKey, Vec<Split>>,
    skipped: Vec<Issue>,
}

impl Found {
    fn skip(&mut self, location: Location, size: u64, head: &[u8]) {
        let (kind, what) = if size == 0 {
            (
                IssueKind::EmptyFile,
                "empty file (not closed before power loss?)".to_string(),
            )
        } else {
            (IssueKind::NotALog, describe(head))
        };
        self.skipped
            .push(Issue::new(kind, location.display(), what));
    }

    fn add(&mut self, location: Location, kind: ContentKind, size: u64, head: &[u8]) {
        let name = location.display();
        match kind {
            ContentKind::CanLog(format) => {
                let start_ns = format.start_ns(head);
                self.groups
                    .entry(SessionKey::Candump { file: name })
                    .or_default()
                    .push(Split {
                        location,
                        size,
                        kind: SplitKind::CanLog(format),
                        start_ns,
                    });
            }
            ContentKind::BoxLog => {
                let header = location
                    .open()
                    .map_err(|e| Issue::new(IssueKind::ReadError, name.clone(), e.to_string()))
                    .and_then(|input| read_header(input, &name));
                match header {
                    Ok(h) => {
                        let key = SessionKey::Box {
                            device_id: h.header.device_id,
                            session: h.header.session,
                        };
                        let start_ns = h
                            .header
                            .start
                            .valid
                            .then(|| u64::try_from(h.header.start.unix_us).ok())
                            .flatten()
                            .map(|us| us.saturating_mul(1000));
                        self.groups.entry(key).or_default().push(Split {
                            location,
                            size,
                            kind: SplitKind::BoxLog(Box::new(h)),
                            start_ns,
                        });
                    }
                    Err(issue) => {
                        self.skipped.push(issue);
                        self.groups
                            .entry(SessionKey::Orphan { file: name })
                            .or_default()
                            .push(Split {
                                location,
                                size,
                                kind: SplitKind::OrphanBoxLog,
                                start_ns: None,
                            });
                    }
                }
            }
            ContentKind::CardImage | ContentKind::Other => {}
        }
    }

    fn into_rides(self) -> Rides {
        let mut sessions: Vec<Session> = self
            .groups
            .into_iter()
            .map(|(key, splits)| group_session(key, splits))
            .collect();
        sessions.sort_by_key(|s| (s.start_ns().unwrap_or(u64::MAX), s.name()));
        // Orphans carry the header issue so the converter reports it with the data.
        let mut skipped = self.skipped;
        for session in &mut sessions {
            if let SessionKey::Orphan { file } = &session.key {
                if let Some(pos) = skipped.iter().position(|i| &i.file == file) {
                    session.issues.push(skipped.remove(pos));
                }
            }
        }
        Rides { sessions, skipped }
    }
}

/// Orders splits by counter, drops duplicates, reports missing counters.
fn group_session(key: SessionKey, mut splits: Vec<Split>) -> Session {
    let mut issues = Vec::new();
    splits.sort_by_key(|s| (s.split_counter().unwrap_or(0), std::cmp::Reverse(s.size)));
    let mut kept: Vec<Split> = Vec::with_capacity(splits.len());
    for split in splits {
        if let (Some(prev), Some(n)) = (kept.last(), split.split_counter()) {
            if prev.split_counter() == Some(n) {
                issues.push(Issue::new(
                    IssueKind::Duplicate,
                    split.name(),
                    format!("split {n} also in {}; the larger copy is used", prev.name()),
                ));
                continue;
            }
            if let Some(p) = prev.split_counter() {
                if n > p + 1 {
                    issues.push(Issue::new(
                        IssueKind::Gap,
                        split.name(),
                        format!("split(s) {}..{} of this session missing", p + 1, n - 1),
                    ));
                }
            }
        }
        kept.push(split);
    }
    if let Some(first) = kept.first().and_then(|s| s.split_counter()) {
        if first > 0 {
            let name = kept.first().map(|s| s.name()).unwrap_or_default();
            issues.push(Issue::new(
                IssueKind::Gap,
                name,
                format!("split(s) 0..{} of this session missing", first - 1),
            ));
        }
    }
    Session {
        key,
        splits: kept,
        issues,
    }
}
