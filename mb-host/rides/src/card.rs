//! Whole SD-card images (MBR + FAT16/FAT32), read with `embedded-sdmmc` — the same library the
//! measurement box writes the card with — over a file-backed block device.
//!
//! Each open file inside an image gets its own `VolumeManager` over its own OS file handle, so
//! several files of one image can be streamed at the same time (k-way merges of sessions).

use std::cell::RefCell;
use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use embedded_sdmmc::{
    Block, BlockCount, BlockDevice, BlockIdx, Mode, RawDirectory, RawFile, RawVolume,
    ShortFileName, TimeSource, Timestamp, VolumeIdx, VolumeManager,
};

/// Directory depth we descend into; the card tree is shallow, this only stops loops on a corrupt FAT.
const MAX_DEPTH: usize = 8;

/// True if the first sector looks like an MBR with a FAT partition.
pub fn looks_like_card_image(head: &[u8]) -> bool {
    let Some(sector) = head.get(..512) else {
        return false;
    };
    if sector.get(510..512) != Some(&[0x55, 0xAA]) {
        return false;
    }
    // Partition entries at 446, 16 bytes each, type byte at +4.
    (0..4).any(|i| {
        let kind = sector.get(446 + i * 16 + 4).copied().unwrap_or(0);
        matches!(kind, 0x01 | 0x04 | 0x06 | 0x0B | 0x0C | 0x0E)
    })
}

/// A block device over an image file. Interior mutability because `BlockDevice` takes `&self`.
pub struct ImageBlockDevice {
    file: RefCell<File>,
    blocks: u32,
}

impl ImageBlockDevice {
    pub fn open(path: &Path) -> io::Result<Self> {
        let file = File::open(path)?;
        let len = file.metadata()?.len();
        let blocks = u32::try_from(len / Block::LEN as u64)
            .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "image larger than 2 TiB"))?;
        Ok(Self {
            file: RefCell::new(file),
            blocks,
        })
    }
}

impl BlockDevice for ImageBlockDevice {
    type Error = io::Error;

    fn read(&self, blocks: &mut [Block], start: BlockIdx) -> Result<(), io::Error> {
        let mut file = self.file.try_borrow_mut().map_err(io::Error::other)?;
        file.seek(SeekFrom::Start(start.into_bytes()))?;
        for block in blocks {
            file.read_exact(&mut block.contents)?;
        }
        Ok(())
    }

    fn write(&self, _blocks: &[Block], _start: BlockIdx) -> Result<(), io::Error> {
        Err(io::Error::new(
            io::ErrorKind::PermissionDenied,
            "card images are opened read-only",
        ))
    }

    fn num_blocks(&self) -> Result<BlockCount, io::Error> {
        Ok(BlockCount(self.blocks))
    }
}

/// Reading never sets timestamps; a fixed time satisfies the trait.
pub struct NoClock;

impl TimeSource for NoClock {
    fn get_timestamp(&self) -> Timestamp {
        Timestamp {
            year_since_1970: 0,
            zero_indexed_month: 0,
            zero_indexed_day: 0,
            hours: 0,
            minutes: 0,
            seconds: 0,
        }
    }
}

type Manager = VolumeManager<ImageBlockDevice, NoClock, { MAX_DEPTH + 1 }, 1, 1>;

fn fat_error(context: &str, e: embedded_sdmmc::Error<io::Error>) -> io::Error {
    match e {
        embedded_sdmmc::Error::DeviceError(io) => io,
        other => io::Error::new(io::ErrorKind::InvalidData, format!("{context}: {other:?}")),
    }
}

/// A file found on a card image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CardEntry {
    /// 8.3 names from the root, e.g. `["S0001", "SPLIT000.MBL"]`.
    pub path: Vec<String>,
    pub size: u32,
}

impl CardEntry {
    pub fn display_path(&self) -> String {
        format!("/{}", self.path.join("/"))
    }
}

/// Lists every regular file on the first FAT partition of the image, depth first, in
/// directory order.
pub fn list_files(image: &Path) -> io::Result<Vec<CardEntry>> {
    let manager: Manager =
        VolumeManager::new_with_limits(ImageBlockDevice::open(image)?, NoClock, 0);
    let volume = manager
        .open_raw_volume(VolumeIdx(0))
        .map_err(|e| fat_error("opening the FAT partition", e))?;
    let root = manager
        .open_root_dir(volume)
        .map_err(|e| fat_error("opening the root directory", e))?;
    let mut out = Vec::new();
    let result = walk(&manager, root, &mut Vec::new(), &mut out);
    let _ = manager.close_dir(root);
    let _ = manager.close_volume(volume);
    result.map(|()| out)
}

fn walk(
    manager: &Manager,
    dir: RawDirectory,
    prefix: &mut Vec<String>,
    out: &mut Vec<CardEntry>,
) -> io::Result<()> {
    let mut subdirs: Vec<ShortFileName> = Vec::new();
    manager
        .iterate_dir(dir, |entry| {
            let name = entry.name.to_string();
            if entry.attributes.is_volume() || name == "." || name == ".." {
                return ControlFlow::Continue(());
            }
            if entry.attributes.is_directory() {
                subdirs.push(entry.name);
            } else {
                let mut path = prefix.clone();
                path.push(name);
                out.push(CardEntry {
                    path,
                    size: entry.size,
                });
            }
            ControlFlow::Continue(())
        })
        .map_err(|e| fat_error("reading a directory", e))?;
    if prefix.len() >= MAX_DEPTH {
        return Ok(());
    }
    for sub in subdirs {
        let child = manager
            .open_dir(dir, sub)
            .map_err(|e| fat_error("opening a directory", e))?;
        prefix.push(sub.to_string());
        let result = walk(manager, child, prefix, out);
        prefix.pop();
        let _ = manager.close_dir(child);
        result?;
    }
    Ok(())
}

/// A file inside a card image, readable and seekable as a normal `std::io` stream.
pub struct CardFile {
    manager: Manager,
    volume: RawVolume,
    dirs: Vec<RawDirectory>,
    file: RawFile,
    len: u32,
}

impl CardFile {
    pub fn open(image: &Path, path: &[String]) -> io::Result<Self> {
        let manager: Manager =
            VolumeManager::new_with_limits(ImageBlockDevice::open(image)?, NoClock, 0);
        let volume = manager
            .open_raw_volume(VolumeIdx(0))
            .map_err(|e| fat_error("opening the FAT partition", e))?;
        let mut dirs = vec![manager
            .open_root_dir(volume)
            .map_err(|e| fat_error("opening the root directory", e))?];
        let (file_name, dir_names) = path
            .split_last()
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "empty path"))?;
        for name in dir_names {
            let parent = *dirs
                .last()
                .ok_or_else(|| io::Error::other("no directory"))?;
            let dir = manager
                .open_dir(parent, name.as_str())
                .map_err(|e| fat_error(name, e))?;
            dirs.push(dir);
        }
        let parent = *dirs
            .last()
            .ok_or_else(|| io::Error::other("no directory"))?;
        let file = manager
            .open_file_in_dir(parent, file_name.as_str(), Mode::ReadOnly)
            .map_err(|e| fat_error(file_name, e))?;
        let len = manager
            .file_length(file)
            .map_err(|e| fat_error(file_name, e))?;
        Ok(Self {
            manager,
            volume,
            dirs,
            file,
            len,
        })
    }

    pub fn len(&self) -> u64 {
        u64::from(self.len)
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl Drop for CardFile {
    fn drop(&mut self) {
        let _ = self.manager.close_file(self.file);
        for dir in self.dirs.drain(..).rev() {
            let _ = self.manager.close_dir(dir);
        }
        let _ = self.manager.close_volume(self.volume);
    }
}

impl Read for CardFile {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let eof = self
            .manager
            .file_eof(self.file)
            .map_err(|e| fat_error("reading", e))?;
        if eof || buf.is_empty() {
            return Ok(0);
        }
        self.manager
            .read(self.file, buf)
            .map_err(|e| fat_error("reading", e))
    }
}

impl Seek for CardFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        let current = self
            .manager
            .file_offset(self.file)
            .map_err(|e| fat_error("seeking", e))?;
        let target = match pos {
            SeekFrom::Start(n) => i128::from(n),
            SeekFrom::Current(d) => i128::from(current) + i128::from(d),
            SeekFrom::End(d) => i128::from(self.len) + i128::from(d),
        };
        let target = u32::try_from(target.clamp(0, i128::from(self.len))).unwrap_or(self.len);
        self.manager
            .file_seek_from_start(self.file, target)
            .map_err(|e| fat_error("seeking", e))?;
        Ok(u64::from(target))
    }
}

/// Where a source file lives.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// A file on the host file system.
    Path(PathBuf),
    /// A file inside a card image.
    InImage { image: PathBuf, entry: CardEntry },
}

impl Location {
    /// Human-readable name for messages: `ride/S0001.MBL` or `card.img:/S0001/SPLIT000.MBL`.
    pub fn display(&self) -> String {
        match self {
            Location::Path(p) => p.display().to_string(),
            Location::InImage { image, entry } => {
                format!("{}:{}", image.display(), entry.display_path())
            }
        }
    }

    /// Opens the file for streaming.
    pub fn open(&self) -> io::Result<Box<dyn ReadSeek>> {
        match self {
            Location::Path(p) => Ok(Box::new(File::open(p)?)),
            Location::InImage { image, entry } => Ok(Box::new(CardFile::open(image, &entry.path)?)),
        }
    }
}

/// `Read + Seek`, object-safe.
pub trait ReadSeek: Read + Seek {}
impl<T: Read + Seek> ReadSeek for T {}
