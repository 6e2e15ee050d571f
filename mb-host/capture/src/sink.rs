//! The measurement box's card layout on a host folder, fed by the box's own recorder.
//!
//! ```text
//! DIR/00000001/00000001.MBL   session 1, split 0
//! DIR/00000001/00000002.MBL   session 1, split 1
//! DIR/00000002/00000001.MBL   next capture
//! ```
//!
//! Names come from `mb_firmware::logger::counter_name`; the blocks come tagged from
//! `mb_firmware::recorder::Recorder` (header block 0 = open the next file, FileEnd = close).
//! [`DirSink`] is that recorder's queue: it writes each block to the file through a buffer that
//! [`DirSink::flush`] empties (the capture loop calls it several times a second, so a kill
//! loses at most that interval) and [`DirSink::sync`] makes durable (`fdatasync`, once a second).
//! A write error is kept: the sink then refuses blocks (the recorder holds and counts them as
//! dropped) and the capture loop stops with the error.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use mb_firmware::logger::{counter_name, LOG_EXTENSION};
use mb_firmware::queue::{BlockSink, BlockTag, QueuedBlock};

/// Buffer in front of the file: 128 blocks (64 KiB), about 3 s of a full 500 kbit/s bus;
/// flushed far more often than it fills.
const WRITE_BUFFER: usize = 64 * 1024;

fn parse_counter(name: &str) -> Option<u32> {
    if name.len() != 8 || !name.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    name.parse().ok()
}

/// The next session number in `dir`: the highest 8-digit folder + 1 (as the box does on a
/// card), 1 for an empty or missing folder.
pub fn next_session(dir: &Path) -> io::Result<u32> {
    let entries = match fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(1),
        Err(e) => return Err(e),
    };
    let mut highest = 0;
    for entry in entries {
        let entry = entry?;
        if entry.file_type()?.is_dir() {
            if let Some(n) = entry.file_name().to_str().and_then(parse_counter) {
                highest = highest.max(n);
            }
        }
    }
    Ok(highest.saturating_add(1))
}

/// `DIR/<session>/<split + 1>.MBL`.
pub fn split_path(dir: &Path, session: u32, split: u32) -> PathBuf {
    dir.join(counter_name(session, None).as_str())
        .join(counter_name(split.saturating_add(1), Some(LOG_EXTENSION)).as_str())
}

struct OpenFile {
    path: PathBuf,
    out: BufWriter<File>,
    bytes: u64,
}

/// Writes tagged blocks into the session/split layout under `dir`.
pub struct DirSink {
    dir: PathBuf,
    open: Option<OpenFile>,
    error: Option<(PathBuf, io::Error)>,
    files: Vec<PathBuf>,
    blocks_written: u64,
}

impl DirSink {
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self {
            dir: dir.into(),
            open: None,
            error: None,
            files: Vec::new(),
            blocks_written: 0,
        }
    }

    /// Files opened so far, in order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// The file being written.
    pub fn current_path(&self) -> Option<&Path> {
        self.open.as_ref().map(|f| f.path.as_path())
    }

    pub fn blocks_written(&self) -> u64 {
        self.blocks_written
    }

    /// The first write error (file and cause); the sink refuses blocks from then on.
    pub fn error(&self) -> Option<&(PathBuf, io::Error)> {
        self.error.as_ref()
    }

    fn fail(&mut self, path: PathBuf, e: io::Error) {
        if self.error.is_none() {
            self.error = Some((path, e));
        }
    }

    /// Hand buffered blocks to the kernel (survives a kill of this process).
    pub fn flush(&mut self) {
        if let Some(f) = self.open.as_mut() {
            if let Err(e) = f.out.flush() {
                let path = f.path.clone();
                self.fail(path, e);
            }
        }
    }

    /// Flush and `fdatasync` (survives a power cut of the host).
    pub fn sync(&mut self) {
        self.flush();
        if let Some(f) = self.open.as_mut() {
            if let Err(e) = f.out.get_ref().sync_data() {
                let path = f.path.clone();
                self.fail(path, e);
            }
        }
    }

    fn close(&mut self) {
        self.sync();
        self.open = None;
    }

    fn open(&mut self, session: u32, split: u32) -> io::Result<()> {
        self.close();
        let path = split_path(&self.dir, session, split);
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent)?;
        }
        // Never overwrite an earlier recording.
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)?;
        self.files.push(path.clone());
        self.open = Some(OpenFile {
            path,
            out: BufWriter::with_capacity(WRITE_BUFFER, file),
            bytes: 0,
        });
        Ok(())
    }

    fn write(&mut self, block: &QueuedBlock) -> io::Result<()> {
        if let BlockTag::FileStart { session, split } = block.tag {
            self.open(session, split)?;
        }
        if block.tag == BlockTag::FileEnd {
            self.close();
            return Ok(());
        }
        let f = self
            .open
            .as_mut()
            .ok_or_else(|| io::Error::other("data block before the file's header block"))?;
        f.out.write_all(&block.data)?;
        f.bytes += block.data.len() as u64;
        self.blocks_written += 1;
        Ok(())
    }
}

impl BlockSink for DirSink {
    fn try_push(&mut self, block: QueuedBlock) -> Result<(), QueuedBlock> {
        if self.error.is_some() {
            return Err(block);
        }
        match self.write(&block) {
            Ok(()) => Ok(()),
            Err(e) => {
                let path = match block.tag {
                    BlockTag::FileStart { session, split } => split_path(&self.dir, session, split),
                    _ => self
                        .current_path()
                        .map_or_else(|| self.dir.clone(), Path::to_path_buf),
                };
                self.fail(path, e);
                Err(block)
            }
        }
    }
    fn free_slots(&self) -> usize {
        if self.error.is_some() {
            0
        } else {
            usize::MAX / 2
        }
    }
    fn capacity_slots(&self) -> usize {
        usize::MAX / 2
    }
}

impl Drop for DirSink {
    fn drop(&mut self) {
        self.close();
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A log folder not made yet, inside a temporary folder removed with the guard.
    pub(crate) fn temp_dir(name: &str) -> (tempfile::TempDir, PathBuf) {
        let tmp = tempfile::Builder::new()
            .prefix(&format!("mb-capture-{name}-"))
            .tempdir()
            .unwrap();
        let dir = tmp.path().join("logs");
        (tmp, dir)
    }

    #[test]
    fn layout_matches_the_box() {
        let d = Path::new("/logs");
        assert_eq!(
            split_path(d, 1, 0),
            Path::new("/logs/00000001/00000001.MBL")
        );
        assert_eq!(
            split_path(d, 12, 1),
            Path::new("/logs/00000012/00000002.MBL")
        );
    }

    #[test]
    fn next_session_counts_folders_only() {
        let (_tmp, d) = temp_dir("next");
        assert_eq!(next_session(&d).unwrap(), 1);
        fs::create_dir_all(d.join("00000003")).unwrap();
        fs::create_dir_all(d.join("00000007")).unwrap();
        fs::create_dir_all(d.join("notes")).unwrap();
        fs::write(d.join("00000009"), b"a file, not a session").unwrap();
        assert_eq!(next_session(&d).unwrap(), 8);
    }

    #[test]
    fn refuses_to_overwrite_and_reports_the_file() {
        let (_tmp, d) = temp_dir("overwrite");
        let mut sink = DirSink::new(&d);
        let start = QueuedBlock {
            tag: BlockTag::FileStart {
                session: 1,
                split: 0,
            },
            data: [7; 512],
        };
        assert!(sink.try_push(start.clone()).is_ok());
        assert!(sink
            .try_push(QueuedBlock {
                tag: BlockTag::FileEnd,
                data: [0; 512]
            })
            .is_ok());
        assert_eq!(fs::read(split_path(&d, 1, 0)).unwrap(), vec![7; 512]);
        // The same file again: refused, error names it, later blocks refused too.
        assert!(sink.try_push(start.clone()).is_err());
        let (path, _) = sink.error().unwrap();
        assert_eq!(path, &split_path(&d, 1, 0));
        assert_eq!(sink.free_slots(), 0);
    }
}
