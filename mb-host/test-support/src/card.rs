//! FAT32 SD-card images for tests: an MBR and one FAT32 partition holding given files, written
//! with `fatfs` (an implementation independent of the `embedded-sdmmc` reader under test).

use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom};
use std::path::Path;

/// Writes a card image (MBR, one FAT32 partition, the given files) for tests and demos, as the
/// box formats its cards apart from the cluster size (small clusters keep test images small).
/// `files`: (path on the card with `/` separators, 8.3 names, e.g. `S0001/00000.MBL`; source).
/// The image is sparse where the OS allows.
pub fn write_image(image: &Path, files: &[(&str, &Path)]) -> io::Result<()> {
    use std::io::Write;

    const PARTITION_START_LBA: u64 = 2048;
    let payload: u64 = files
        .iter()
        .map(|(_, src)| std::fs::metadata(src).map(|m| m.len()).unwrap_or(0))
        .sum();
    // FAT32 needs at least 65525 clusters: 48 MiB with 512-byte clusters, plus the payload.
    let part_bytes = (48u64 << 20).max(payload + payload / 4 + (16 << 20));
    let part_sectors = part_bytes / 512;
    let total = (PARTITION_START_LBA + part_sectors) * 512;
    let mut disk = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(true)
        .open(image)?;
    disk.set_len(total)?;
    let mut mbr = [0u8; 512];
    let entry = &mut mbr[446..462];
    entry[4] = 0x0C; // FAT32 LBA
    entry[8..12].copy_from_slice(&(PARTITION_START_LBA as u32).to_le_bytes());
    entry[12..16].copy_from_slice(&(part_sectors as u32).to_le_bytes());
    mbr[510] = 0x55;
    mbr[511] = 0xAA;
    disk.write_all(&mbr)?;
    let mut part = PartitionSlice {
        disk,
        start: PARTITION_START_LBA * 512,
        len: part_sectors * 512,
        pos: 0,
    };
    fatfs::format_volume(
        &mut part,
        fatfs::FormatVolumeOptions::new()
            .fat_type(fatfs::FatType::Fat32)
            .bytes_per_cluster(512)
            .volume_label(*b"MB CARD    "),
    )?;
    part.pos = 0;
    let fs = fatfs::FileSystem::new(part, fatfs::FsOptions::new())?;
    let root = fs.root_dir();
    for (card_path, src) in files {
        if let Some((dir, _)) = card_path.rsplit_once('/') {
            let mut sofar = String::new();
            for part in dir.split('/') {
                if !sofar.is_empty() {
                    sofar.push('/');
                }
                sofar.push_str(part);
                if root.open_dir(&sofar).is_err() {
                    root.create_dir(&sofar)?;
                }
            }
        }
        let mut out = root.create_file(card_path)?;
        out.truncate()?;
        io::copy(&mut File::open(src)?, &mut out)?;
        out.flush()?;
    }
    drop(root);
    fs.unmount()?;
    Ok(())
}

/// A byte range of a disk image as a stream (the FAT partition).
struct PartitionSlice {
    disk: File,
    start: u64,
    len: u64,
    pos: u64,
}

impl Read for PartitionSlice {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let max = (self.len - self.pos.min(self.len)).min(buf.len() as u64) as usize;
        self.disk.seek(SeekFrom::Start(self.start + self.pos))?;
        let n = self.disk.read(buf.get_mut(..max).unwrap_or_default())?;
        self.pos += n as u64;
        Ok(n)
    }
}

impl io::Write for PartitionSlice {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let max = (self.len - self.pos.min(self.len)).min(buf.len() as u64) as usize;
        self.disk.seek(SeekFrom::Start(self.start + self.pos))?;
        let n = self.disk.write(buf.get(..max).unwrap_or_default())?;
        self.pos += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.disk.flush()
    }
}

impl Seek for PartitionSlice {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        let target = match pos {
            SeekFrom::Start(n) => i128::from(n),
            SeekFrom::Current(d) => i128::from(self.pos) + i128::from(d),
            SeekFrom::End(d) => i128::from(self.len) + i128::from(d),
        };
        if target < 0 {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "seek before start",
            ));
        }
        self.pos = target as u64;
        Ok(self.pos)
    }
}
