//! Where the measurement box's card blocks go: the blocks `mb-firmware`'s recorder queues for
//! its SD writer (headers, record blocks, file ends), written as on the card
//! (`DIR/<session>/<split + 1>.MBL`, 8 decimal digits each, as `mb-firmware`'s queue names
//! them), kept in memory, or discarded.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use mb_firmware::queue::{BlockTag, QueuedBlock};
use mb_log::{decode_all, Record};

/// The card side of the box's block queue. The simulated card never stalls or refuses a
/// block, so the box drops nothing.
pub trait RecordSink {
    /// The next block the box queued, in queue order.
    fn block(&mut self, block: &QueuedBlock);
}

/// Discards everything (benches, tests that only need the time series).
#[derive(Debug, Default)]
pub struct NullSink {
    /// Blocks seen.
    pub blocks: u64,
}

impl RecordSink for NullSink {
    fn block(&mut self, _block: &QueuedBlock) {
        self.blocks += 1;
    }
}

/// Keeps the card's bytes in memory (tests): every file the box wrote, in order.
#[derive(Debug, Default)]
pub struct VecSink {
    files: Vec<Vec<u8>>,
}

impl VecSink {
    /// The files' bytes, in the order the box opened them.
    pub fn files(&self) -> &[Vec<u8>] {
        &self.files
    }

    /// Every record of every file, in write order, as the host's decoder reads them.
    pub fn records(&self) -> Vec<Record> {
        self.files
            .iter()
            .flat_map(|f| decode_all(f).files.into_iter().flat_map(|d| d.records))
            .collect()
    }
}

impl RecordSink for VecSink {
    fn block(&mut self, block: &QueuedBlock) {
        match block.tag {
            BlockTag::FileStart { .. } => self.files.push(block.data.to_vec()),
            BlockTag::Body => {
                if let Some(f) = self.files.last_mut() {
                    f.extend_from_slice(&block.data);
                }
            }
            BlockTag::FileEnd => {}
        }
    }
}

/// Writes the queued blocks to files the way the box's SD writer does: `FileStart` opens
/// `/<session>/<split + 1>.MBL`, `Body` appends, `FileEnd` closes.
pub struct CardFiles {
    root: PathBuf,
    out: Option<io::BufWriter<fs::File>>,
    files: Vec<PathBuf>,
    bytes: u64,
    error: Option<io::Error>,
}

impl CardFiles {
    /// Files go below `root`.
    pub fn new(root: &Path) -> Self {
        Self {
            root: root.to_path_buf(),
            out: None,
            files: Vec::new(),
            bytes: 0,
            error: None,
        }
    }

    /// Path of a split file.
    pub fn split_path(root: &Path, session: u32, split: u32) -> PathBuf {
        root.join(format!("{session:08}"))
            .join(format!("{:08}.MBL", split.saturating_add(1)))
    }

    /// Bytes written.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Close the last file; the files written, or the first I/O error (naming the file).
    pub fn finish(mut self) -> io::Result<Vec<PathBuf>> {
        self.close()?;
        match self.error.take() {
            Some(e) => Err(e),
            None => Ok(self.files),
        }
    }

    fn close(&mut self) -> io::Result<()> {
        if let Some(mut out) = self.out.take() {
            out.flush()?;
        }
        Ok(())
    }

    fn handle(&mut self, block: &QueuedBlock) -> io::Result<()> {
        match block.tag {
            BlockTag::FileStart { session, split } => {
                self.close()?;
                let path = Self::split_path(&self.root, session, split);
                if let Some(dir) = path.parent() {
                    fs::create_dir_all(dir)
                        .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", dir.display())))?;
                }
                let file = fs::File::create(&path)
                    .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
                let mut out = io::BufWriter::new(file);
                out.write_all(&block.data)?;
                self.bytes += block.data.len() as u64;
                self.out = Some(out);
                self.files.push(path);
            }
            BlockTag::Body => {
                if let Some(out) = self.out.as_mut() {
                    out.write_all(&block.data)?;
                    self.bytes += block.data.len() as u64;
                }
            }
            BlockTag::FileEnd => self.close()?,
        }
        Ok(())
    }
}

impl RecordSink for CardFiles {
    fn block(&mut self, block: &QueuedBlock) {
        if let Err(e) = self.handle(block) {
            if self.error.is_none() {
                self.error = Some(e);
            }
        }
    }
}
