//! The 512-byte block frame shared by header and data blocks (LOG_FORMAT.md section 2).

use crate::record::Records;

/// SD sector size; every block of a log file is exactly this long.
pub const BLOCK_SIZE: usize = 512;
/// One block, as written to (or read from) one SD sector.
pub type Block = [u8; BLOCK_SIZE];
/// First four bytes of every block.
pub const BLOCK_MAGIC: [u8; 4] = *b"MBLK";
/// Format major version, byte 4 of every block. Readers refuse other majors.
pub const FORMAT_MAJOR: u8 = 1;
/// Format minor version, written in the file header. Minor bumps are backwards compatible.
pub const FORMAT_MINOR: u16 = 0;
/// Bytes of the block frame before the payload.
pub const BLOCK_HEADER_LEN: usize = 24;
/// Offset of the trailing CRC-32.
pub const BLOCK_CRC_OFFSET: usize = BLOCK_SIZE - 4;
/// Payload bytes per block (records or header stream).
pub const PAYLOAD_CAPACITY: usize = BLOCK_CRC_OFFSET - BLOCK_HEADER_LEN;

/// CRC-32/ISO-HDLC (the zlib/Ethernet CRC: poly 0x04C11DB7 reflected, init and xorout 0xFFFFFFFF).
pub static CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// The same CRC with slice-by-16 tables (16 KiB instead of 1 KiB): checking every block's CRC
/// is the largest single cost of reading a log on a host, and this is several times faster.
#[cfg(feature = "fast-crc")]
static BLOCK_CRC32: crc::Crc<u32, crc::Table<16>> =
    crc::Crc::<u32, crc::Table<16>>::new(&crc::CRC_32_ISO_HDLC);

/// CRC-32 of a block's bytes 0..508 ([`CRC32`]; with feature `fast-crc` the tables are larger).
fn block_crc(bytes: &[u8]) -> u32 {
    #[cfg(feature = "fast-crc")]
    return BLOCK_CRC32.checksum(bytes);
    #[cfg(not(feature = "fast-crc"))]
    return CRC32.checksum(bytes);
}

/// What a block carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum BlockKind {
    /// Part of the file header stream (fixed header fields, then the config text).
    Header = 1,
    /// Records.
    Data = 2,
}

/// Why a 512-byte block was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BlockErrorKind {
    /// All 512 bytes are 0x00 (pre-allocated or never written).
    Zero,
    /// All 512 bytes are 0xFF (erased flash).
    Erased,
    /// The first four bytes are not [`BLOCK_MAGIC`].
    BadMagic,
    /// The magic matches but the major version is not [`FORMAT_MAJOR`].
    UnsupportedVersion(u8),
    /// Stored CRC does not match the CRC of bytes 0..508 (bit flip, torn write).
    CrcMismatch { stored: u32, computed: u32 },
    /// CRC is good but the kind byte is unknown.
    UnknownKind(u8),
    /// CRC is good but the payload length exceeds [`PAYLOAD_CAPACITY`].
    BadPayloadLen(u16),
}

/// A rejected block. `seq` is present only when the CRC verified it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BlockError {
    pub kind: BlockErrorKind,
    pub seq: Option<u32>,
}

impl core::fmt::Display for BlockErrorKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Zero => f.write_str("zero-filled block"),
            Self::Erased => f.write_str("erased (0xFF) block"),
            Self::BadMagic => f.write_str("bad block magic"),
            Self::UnsupportedVersion(v) => write!(f, "unsupported format major version {v}"),
            Self::CrcMismatch { stored, computed } => {
                write!(
                    f,
                    "CRC mismatch (stored {stored:#010x}, computed {computed:#010x})"
                )
            }
            Self::UnknownKind(k) => write!(f, "unknown block kind {k}"),
            Self::BadPayloadLen(n) => write!(f, "payload length {n} exceeds {PAYLOAD_CAPACITY}"),
        }
    }
}

impl core::fmt::Display for BlockError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.seq {
            Some(seq) => write!(f, "block seq {seq}: {}", self.kind),
            None => write!(f, "{}", self.kind),
        }
    }
}

impl core::error::Error for BlockError {}

/// A verified block: its frame fields and payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BlockView<'a> {
    pub kind: BlockKind,
    /// Per-file block sequence number: 0 for the first header block, +1 per block.
    pub seq: u32,
    /// Identifies the file (see `FileHeader::file_tag`); all blocks of a file share it.
    pub file_tag: u32,
    /// Data blocks: monotonic µs base that record deltas are relative to. Header blocks: 0.
    pub base_t_us: u64,
    /// The used payload bytes (`payload_len` of them).
    pub payload: &'a [u8],
}

impl<'a> BlockView<'a> {
    /// The records of a data block (an empty iterator for header blocks).
    pub fn records(&self) -> Records<'a> {
        match self.kind {
            BlockKind::Data => Records::new(self.payload, self.base_t_us),
            BlockKind::Header => Records::new(&[], 0),
        }
    }
}

fn u16_at(b: &Block, at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}
fn u32_at(b: &Block, at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}
fn u64_at(b: &Block, at: usize) -> u64 {
    let mut x = [0u8; 8];
    x.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(x)
}

/// Verify one block and expose its fields. Never panics.
pub fn decode_block(block: &Block) -> Result<BlockView<'_>, BlockError> {
    let fail = |kind| Err(BlockError { kind, seq: None });
    if block[0..4] != BLOCK_MAGIC {
        if block.iter().all(|&b| b == 0) {
            return fail(BlockErrorKind::Zero);
        }
        if block.iter().all(|&b| b == 0xFF) {
            return fail(BlockErrorKind::Erased);
        }
        return fail(BlockErrorKind::BadMagic);
    }
    if block[4] != FORMAT_MAJOR {
        return fail(BlockErrorKind::UnsupportedVersion(block[4]));
    }
    let stored = u32_at(block, BLOCK_CRC_OFFSET);
    let computed = block_crc(&block[..BLOCK_CRC_OFFSET]);
    if stored != computed {
        return fail(BlockErrorKind::CrcMismatch { stored, computed });
    }
    let seq = u32_at(block, 8);
    let verified = |kind| {
        Err(BlockError {
            kind,
            seq: Some(seq),
        })
    };
    let kind = match block[5] {
        1 => BlockKind::Header,
        2 => BlockKind::Data,
        k => return verified(BlockErrorKind::UnknownKind(k)),
    };
    let payload_len = u16_at(block, 6);
    if usize::from(payload_len) > PAYLOAD_CAPACITY {
        return verified(BlockErrorKind::BadPayloadLen(payload_len));
    }
    Ok(BlockView {
        kind,
        seq,
        file_tag: u32_at(block, 12),
        base_t_us: u64_at(block, 16),
        payload: &block[BLOCK_HEADER_LEN..BLOCK_HEADER_LEN + usize::from(payload_len)],
    })
}

/// Write the frame fields and CRC into `block` whose payload bytes are already in place
/// (and whose tail is zero). `payload_len` must be <= PAYLOAD_CAPACITY (callers guarantee it).
pub(crate) fn seal(
    block: &mut Block,
    kind: BlockKind,
    payload_len: usize,
    seq: u32,
    file_tag: u32,
    base_t_us: u64,
) {
    let payload_len = payload_len.min(PAYLOAD_CAPACITY) as u16;
    block[0..4].copy_from_slice(&BLOCK_MAGIC);
    block[4] = FORMAT_MAJOR;
    block[5] = kind as u8;
    block[6..8].copy_from_slice(&payload_len.to_le_bytes());
    block[8..12].copy_from_slice(&seq.to_le_bytes());
    block[12..16].copy_from_slice(&file_tag.to_le_bytes());
    block[16..24].copy_from_slice(&base_t_us.to_le_bytes());
    let crc = block_crc(&block[..BLOCK_CRC_OFFSET]);
    block[BLOCK_CRC_OFFSET..].copy_from_slice(&crc.to_le_bytes());
}
