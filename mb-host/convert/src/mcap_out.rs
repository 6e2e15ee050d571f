//! A streaming MCAP writer built for the converter's hot path.
//!
//! Same file layout as the `mcap` crate's `Writer` with its default options (magic, header,
//! schema and channel records inside the chunks where they are first used, zstd chunks, one
//! message index per channel after each chunk, metadata and attachment records between chunks,
//! data end with the data-section CRC, a summary with schemas, channels, statistics, chunk,
//! attachment and metadata indexes, summary offsets, footer with the summary CRC), but built
//! differently:
//!
//! - a chunk's records are assembled uncompressed in one reused buffer (message payloads are
//!   encoded straight into it, no copy), then compressed with one zstd call per chunk on a
//!   reused context, exactly as `zstd::bulk::compress` would, and its CRC is taken in one pass;
//!   the crate's writer pushes every record field (1-8 bytes) through a streaming zstd encoder
//!   and a CRC writer, which costs several times the compression itself for small messages;
//! - optionally, chunks are compressed on one background thread while the next chunk fills
//!   (two chunk buffers in flight, so memory stays bounded).
//!
//! Records are serialised by hand in the MCAP spec's little-endian layout
//! (<https://mcap.dev/spec>); the tests read every output back with the `mcap` crate's reader
//! (summary, chunk indexes, message indexes, CRCs) and the official Python reader.

use std::collections::BTreeMap;
use std::io::{self, Write};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The MCAP magic, at both ends of the file.
pub const MAGIC: &[u8] = b"\x89MCAP0\r\n";

mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const ATTACHMENT: u8 = 0x09;
    pub const ATTACHMENT_INDEX: u8 = 0x0A;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// Opcode + record length + channel id + sequence + log time + publish time.
const MESSAGE_PREFIX: usize = 1 + 8 + 2 + 4 + 8 + 8;
const COMPRESSION: &str = "zstd";

fn put_u16(b: &mut Vec<u8>, v: u16) {
    b.extend_from_slice(&v.to_le_bytes());
}
fn put_u32(b: &mut Vec<u8>, v: u32) {
    b.extend_from_slice(&v.to_le_bytes());
}
fn put_u64(b: &mut Vec<u8>, v: u64) {
    b.extend_from_slice(&v.to_le_bytes());
}
fn put_str(b: &mut Vec<u8>, s: &str) {
    put_u32(b, s.len() as u32);
    b.extend_from_slice(s.as_bytes());
}
fn put_string_map(b: &mut Vec<u8>, m: &BTreeMap<String, String>) {
    let len: usize = m.iter().map(|(k, v)| 8 + k.len() + v.len()).sum();
    put_u32(b, len as u32);
    for (k, v) in m {
        put_str(b, k);
        put_str(b, v);
    }
}

/// Appends a whole record: opcode, length, then what `body` writes.
fn put_record(b: &mut Vec<u8>, opcode: u8, body: impl FnOnce(&mut Vec<u8>)) {
    b.push(opcode);
    let len_at = b.len();
    put_u64(b, 0);
    let start = b.len();
    body(b);
    let len = (b.len() - start) as u64;
    b[len_at..len_at + 8].copy_from_slice(&len.to_le_bytes());
}

/// Totals, as in the Statistics record.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Stats {
    pub messages: u64,
    pub chunks: u32,
    pub attachments: u32,
    pub metadata: u32,
    pub schemas: u16,
    pub channels: u32,
    /// Uncompressed bytes of all chunk records.
    pub chunk_bytes: u64,
    /// Compressed bytes of all chunk records.
    pub compressed_bytes: u64,
    /// Time spent in zstd on the chunks (on whichever thread compressed them).
    pub zstd: Duration,
}

impl Stats {
    /// Adds another file's totals.
    pub fn add(&mut self, o: &Stats) {
        self.messages += o.messages;
        self.chunks += o.chunks;
        self.attachments += o.attachments;
        self.metadata += o.metadata;
        self.schemas = self.schemas.saturating_add(o.schemas);
        self.channels += o.channels;
        self.chunk_bytes += o.chunk_bytes;
        self.compressed_bytes += o.compressed_bytes;
        self.zstd += o.zstd;
    }
}

/// One chunk being filled.
struct ChunkBuf {
    records: Vec<u8>,
    /// Serialised message index entries (log time, offset) per channel id.
    index: Vec<Vec<u8>>,
    /// Channels with entries in `index`.
    touched: Vec<u16>,
    times: Option<(u64, u64)>,
}

impl ChunkBuf {
    fn new(capacity: usize) -> Self {
        Self {
            records: Vec::with_capacity(capacity),
            index: Vec::new(),
            touched: Vec::new(),
            times: None,
        }
    }

    fn clear(&mut self) {
        self.records.clear();
        for &c in &self.touched {
            if let Some(v) = self.index.get_mut(usize::from(c)) {
                v.clear();
            }
        }
        self.touched.clear();
        self.times = None;
    }
}

/// A chunk compressed: its records' CRC and the zstd frame.
struct Compressed {
    chunk: ChunkBuf,
    crc: u32,
    zstd: Vec<u8>,
    zstd_time: Duration,
}

/// Compresses chunks: on the calling thread or on one worker thread.
enum Compressor {
    Inline {
        ctx: zstd::bulk::Compressor<'static>,
        out: Vec<u8>,
    },
    Worker {
        to_worker: Option<mpsc::SyncSender<(ChunkBuf, Vec<u8>)>>,
        from_worker: mpsc::Receiver<io::Result<Compressed>>,
        handle: Option<JoinHandle<()>>,
        /// Chunks sent and not yet received.
        in_flight: usize,
        /// Buffers to reuse.
        spare: Vec<(ChunkBuf, Vec<u8>)>,
    },
}

/// Compresses `input` into `out` (one zstd frame); returns the time zstd took.
fn compress_into(
    ctx: &mut zstd::bulk::Compressor<'static>,
    input: &[u8],
    out: &mut Vec<u8>,
) -> io::Result<Duration> {
    out.clear();
    out.reserve(zstd::zstd_safe::compress_bound(input.len()));
    let t = Instant::now();
    ctx.compress_to_buffer(input, out)?;
    Ok(t.elapsed())
}

/// A streaming MCAP writer (see the module documentation).
pub struct McapWriter<W: Write> {
    out: W,
    /// Bytes written so far.
    pos: u64,
    /// CRC of everything written, from the magic on (the data-section CRC).
    crc: crc32fast::Hasher,
    chunk: ChunkBuf,
    chunk_target: usize,
    compressor: Compressor,
    /// Scratch for records written outside chunks.
    scratch: Vec<u8>,
    schema_records: Vec<u8>,
    channel_records: Vec<u8>,
    chunk_indexes: Vec<u8>,
    attachment_indexes: Vec<u8>,
    metadata_indexes: Vec<u8>,
    next_schema: u16,
    next_channel: u16,
    channel_messages: Vec<u64>,
    times: Option<(u64, u64)>,
    stats: Stats,
}

impl<W: Write> McapWriter<W> {
    /// Starts a file: magic and header. `level` is zstd's (0 = its default, 3); `worker` compresses
    /// chunks on a background thread.
    pub fn new(
        out: W,
        profile: &str,
        library: &str,
        chunk_size: u64,
        level: i32,
        worker: bool,
    ) -> io::Result<Self> {
        let chunk_target = usize::try_from(chunk_size.max(1)).unwrap_or(usize::MAX >> 1);
        let capacity = chunk_target.saturating_add(64 << 10).min(64 << 20);
        let compressor = if worker {
            let (to_worker, jobs) = mpsc::sync_channel::<(ChunkBuf, Vec<u8>)>(1);
            let (results, from_worker) = mpsc::sync_channel(2);
            let mut ctx = zstd::bulk::Compressor::new(level)?;
            let handle = std::thread::Builder::new()
                .name("mcap-zstd".into())
                .spawn(move || {
                    for (chunk, mut zstd) in jobs {
                        let r =
                            compress_into(&mut ctx, &chunk.records, &mut zstd).map(|zstd_time| {
                                Compressed {
                                    crc: crc32fast::hash(&chunk.records),
                                    chunk,
                                    zstd,
                                    zstd_time,
                                }
                            });
                        if results.send(r).is_err() {
                            break;
                        }
                    }
                })?;
            Compressor::Worker {
                to_worker: Some(to_worker),
                from_worker,
                handle: Some(handle),
                in_flight: 0,
                spare: Vec::new(),
            }
        } else {
            Compressor::Inline {
                ctx: zstd::bulk::Compressor::new(level)?,
                out: Vec::new(),
            }
        };
        let mut w = Self {
            out,
            pos: 0,
            crc: crc32fast::Hasher::new(),
            chunk: ChunkBuf::new(capacity),
            chunk_target,
            compressor,
            scratch: Vec::with_capacity(4096),
            schema_records: Vec::new(),
            channel_records: Vec::new(),
            chunk_indexes: Vec::new(),
            attachment_indexes: Vec::new(),
            metadata_indexes: Vec::new(),
            next_schema: 1,
            next_channel: 1,
            channel_messages: Vec::new(),
            times: None,
            stats: Stats::default(),
        };
        w.scratch.extend_from_slice(MAGIC);
        put_record(&mut w.scratch, op::HEADER, |b| {
            put_str(b, profile);
            put_str(b, library);
        });
        w.write_scratch()?;
        Ok(w)
    }

    fn emit(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.out.write_all(bytes)?;
        self.crc.update(bytes);
        self.pos += bytes.len() as u64;
        Ok(())
    }

    fn write_scratch(&mut self) -> io::Result<()> {
        let scratch = std::mem::take(&mut self.scratch);
        let r = self.emit(&scratch);
        self.scratch = scratch;
        self.scratch.clear();
        r
    }

    /// Adds a schema (written into the current chunk and repeated in the summary); returns its
    /// id (from 1).
    pub fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> io::Result<u16> {
        self.roll()?;
        let id = self.next_schema;
        self.next_schema = id
            .checked_add(1)
            .ok_or_else(|| io::Error::other("more than 65535 MCAP schemas"))?;
        let body = |b: &mut Vec<u8>| {
            put_u16(b, id);
            put_str(b, name);
            put_str(b, encoding);
            put_u32(b, data.len() as u32);
            b.extend_from_slice(data);
        };
        put_record(&mut self.chunk.records, op::SCHEMA, body);
        put_record(&mut self.schema_records, op::SCHEMA, body);
        self.stats.schemas += 1;
        Ok(id)
    }

    /// Adds a channel (written into the current chunk and repeated in the summary); returns its
    /// id (from 1).
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> io::Result<u16> {
        self.roll()?;
        let id = self.next_channel;
        self.next_channel = id
            .checked_add(1)
            .ok_or_else(|| io::Error::other("more than 65535 MCAP channels"))?;
        let body = |b: &mut Vec<u8>| {
            put_u16(b, id);
            put_u16(b, schema_id);
            put_str(b, topic);
            put_str(b, message_encoding);
            put_string_map(b, metadata);
        };
        put_record(&mut self.chunk.records, op::CHANNEL, body);
        put_record(&mut self.channel_records, op::CHANNEL, body);
        self.stats.channels += 1;
        let idx = usize::from(id);
        if self.channel_messages.len() <= idx {
            self.channel_messages.resize(idx + 1, 0);
        }
        Ok(id)
    }

    /// Writes a message on `channel` (an id from [`Self::add_channel`]) whose payload `encode`
    /// appends to the buffer it gets; returns the payload as written.
    pub fn message(
        &mut self,
        channel: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        encode: impl FnOnce(&mut Vec<u8>),
    ) -> io::Result<&[u8]> {
        let idx = usize::from(channel);
        if idx >= self.channel_messages.len() || idx == 0 {
            return Err(io::Error::other(format!(
                "message on unknown MCAP channel {channel}"
            )));
        }
        self.roll()?;
        let chunk = &mut self.chunk;
        let offset = chunk.records.len() as u64;
        let b = &mut chunk.records;
        b.push(op::MESSAGE);
        put_u64(b, 0);
        put_u16(b, channel);
        put_u32(b, sequence);
        put_u64(b, log_time);
        put_u64(b, publish_time);
        let data_start = b.len();
        encode(b);
        let len = (b.len() - offset as usize - 9) as u64;
        let at = offset as usize + 1;
        b[at..at + 8].copy_from_slice(&len.to_le_bytes());
        debug_assert_eq!(data_start, offset as usize + MESSAGE_PREFIX);

        if chunk.index.len() <= idx {
            chunk.index.resize_with(idx + 1, Vec::new);
        }
        let entries = &mut chunk.index[idx];
        if entries.is_empty() {
            chunk.touched.push(channel);
        }
        entries.extend_from_slice(&log_time.to_le_bytes());
        entries.extend_from_slice(&offset.to_le_bytes());
        chunk.times = Some(match chunk.times {
            None => (log_time, log_time),
            Some((a, z)) => (a.min(log_time), z.max(log_time)),
        });
        self.times = Some(match self.times {
            None => (log_time, log_time),
            Some((a, z)) => (a.min(log_time), z.max(log_time)),
        });
        self.channel_messages[idx] += 1;
        self.stats.messages += 1;
        Ok(&self.chunk.records[data_start..])
    }

    /// Starts a new chunk once the current one has reached the target size (checked before each
    /// record, as the `mcap` crate's writer does, so a channel and its first message share a
    /// chunk).
    #[inline]
    fn roll(&mut self) -> io::Result<()> {
        if self.chunk.records.len() > self.chunk_target {
            self.finish_chunk()?;
        }
        Ok(())
    }

    /// Closes the current chunk (if it holds anything): compressed here, or handed to the worker
    /// (after writing the chunk the worker had, so at most one is in flight).
    fn finish_chunk(&mut self) -> io::Result<()> {
        if self.chunk.records.is_empty() {
            return Ok(());
        }
        let capacity = self.chunk.records.capacity();
        match &mut self.compressor {
            Compressor::Inline { ctx, out } => {
                let mut zstd = std::mem::take(out);
                let zstd_time = compress_into(ctx, &self.chunk.records, &mut zstd)?;
                let crc = crc32fast::hash(&self.chunk.records);
                let chunk = std::mem::replace(&mut self.chunk, ChunkBuf::new(0));
                let done = Compressed {
                    chunk,
                    crc,
                    zstd,
                    zstd_time,
                };
                let r = self.write_chunk(&done);
                let Compressed {
                    mut chunk, zstd, ..
                } = done;
                chunk.clear();
                self.chunk = chunk;
                if let Compressor::Inline { out, .. } = &mut self.compressor {
                    *out = zstd;
                }
                r
            }
            Compressor::Worker { .. } => {
                self.drain()?;
                let Compressor::Worker {
                    to_worker,
                    in_flight,
                    spare,
                    ..
                } = &mut self.compressor
                else {
                    unreachable!("matched above")
                };
                let (next, out) = spare
                    .pop()
                    .unwrap_or_else(|| (ChunkBuf::new(capacity), Vec::new()));
                let full = std::mem::replace(&mut self.chunk, next);
                to_worker
                    .as_ref()
                    .and_then(|s| s.send((full, out)).ok())
                    .ok_or_else(|| io::Error::other("zstd worker stopped"))?;
                *in_flight += 1;
                Ok(())
            }
        }
    }

    /// Writes every chunk the worker holds, keeping the buffers for reuse.
    fn drain(&mut self) -> io::Result<()> {
        loop {
            let Compressor::Worker {
                from_worker,
                in_flight,
                ..
            } = &mut self.compressor
            else {
                return Ok(());
            };
            if *in_flight == 0 {
                return Ok(());
            }
            let done = from_worker
                .recv()
                .map_err(|_| io::Error::other("zstd worker stopped"))??;
            *in_flight -= 1;
            self.write_chunk(&done)?;
            if let Compressor::Worker { spare, .. } = &mut self.compressor {
                let Compressed {
                    mut chunk, zstd, ..
                } = done;
                chunk.clear();
                spare.push((chunk, zstd));
            }
        }
    }

    /// Flushes the open chunk and waits for every compressed chunk to be written.
    fn settle(&mut self) -> io::Result<()> {
        self.finish_chunk()?;
        self.drain()
    }

    /// Writes a compressed chunk, its message indexes, and notes its chunk index.
    fn write_chunk(&mut self, done: &Compressed) -> io::Result<()> {
        let chunk = &done.chunk;
        let chunk_start = self.pos;
        let (start, end) = chunk.times.unwrap_or((0, 0));
        let uncompressed = chunk.records.len() as u64;
        let compressed = done.zstd.len() as u64;
        self.scratch.clear();
        let b = &mut self.scratch;
        b.push(op::CHUNK);
        put_u64(
            b,
            8 + 8 + 8 + 4 + 4 + COMPRESSION.len() as u64 + 8 + compressed,
        );
        put_u64(b, start);
        put_u64(b, end);
        put_u64(b, uncompressed);
        put_u32(b, done.crc);
        put_str(b, COMPRESSION);
        put_u64(b, compressed);
        self.write_scratch()?;
        self.emit(&done.zstd)?;
        let chunk_length = self.pos - chunk_start;

        // Message indexes, by channel id.
        let mut touched = chunk.touched.clone();
        touched.sort_unstable();
        let index_start = self.pos;
        let mut offsets: Vec<(u16, u64)> = Vec::with_capacity(touched.len());
        for &c in &touched {
            let entries = chunk.index.get(usize::from(c)).map_or(&[][..], |v| &v[..]);
            offsets.push((c, self.pos + self.scratch.len() as u64));
            put_record(&mut self.scratch, op::MESSAGE_INDEX, |b| {
                put_u16(b, c);
                put_u32(b, entries.len() as u32);
                b.extend_from_slice(entries);
            });
        }
        self.write_scratch()?;
        let index_length = self.pos - index_start;

        put_record(&mut self.chunk_indexes, op::CHUNK_INDEX, |b| {
            put_u64(b, start);
            put_u64(b, end);
            put_u64(b, chunk_start);
            put_u64(b, chunk_length);
            put_u32(b, (offsets.len() * 10) as u32);
            for (c, o) in &offsets {
                put_u16(b, *c);
                put_u64(b, *o);
            }
            put_u64(b, index_length);
            put_str(b, COMPRESSION);
            put_u64(b, compressed);
            put_u64(b, uncompressed);
        });
        self.stats.chunks += 1;
        self.stats.chunk_bytes += uncompressed;
        self.stats.compressed_bytes += compressed;
        self.stats.zstd += done.zstd_time;
        Ok(())
    }

    /// Writes an attachment record (between chunks) and notes its index.
    pub fn attach(
        &mut self,
        log_time: u64,
        create_time: u64,
        name: &str,
        media_type: &str,
        data: &[u8],
    ) -> io::Result<()> {
        self.settle()?;
        let offset = self.pos;
        self.scratch.clear();
        put_record(&mut self.scratch, op::ATTACHMENT, |b| {
            let start = b.len();
            put_u64(b, log_time);
            put_u64(b, create_time);
            put_str(b, name);
            put_str(b, media_type);
            put_u64(b, data.len() as u64);
            b.extend_from_slice(data);
            let crc = crc32fast::hash(&b[start..]);
            put_u32(b, crc);
        });
        self.write_scratch()?;
        let length = self.pos - offset;
        put_record(&mut self.attachment_indexes, op::ATTACHMENT_INDEX, |b| {
            put_u64(b, offset);
            put_u64(b, length);
            put_u64(b, log_time);
            put_u64(b, create_time);
            put_u64(b, data.len() as u64);
            put_str(b, name);
            put_str(b, media_type);
        });
        self.stats.attachments += 1;
        Ok(())
    }

    /// Writes a metadata record (between chunks) and notes its index.
    pub fn metadata(&mut self, name: &str, metadata: &BTreeMap<String, String>) -> io::Result<()> {
        self.settle()?;
        let offset = self.pos;
        self.scratch.clear();
        put_record(&mut self.scratch, op::METADATA, |b| {
            put_str(b, name);
            put_string_map(b, metadata);
        });
        self.write_scratch()?;
        let length = self.pos - offset;
        put_record(&mut self.metadata_indexes, op::METADATA_INDEX, |b| {
            put_u64(b, offset);
            put_u64(b, length);
            put_str(b, name);
        });
        self.stats.metadata += 1;
        Ok(())
    }

    /// Writes the last chunk, data end, summary, summary offsets, footer and magic; returns the
    /// totals and the output.
    pub fn finish(mut self) -> io::Result<(Stats, W)> {
        self.settle()?;
        self.stop_worker()?;
        let data_crc = std::mem::replace(&mut self.crc, crc32fast::Hasher::new()).finalize();
        self.scratch.clear();
        put_record(&mut self.scratch, op::DATA_END, |b| put_u32(b, data_crc));
        self.write_scratch()?;

        // The summary: its CRC starts here (self.crc was reset above, and DataEnd is not in it).
        self.crc = crc32fast::Hasher::new();
        let summary_start = self.pos;
        let mut groups: Vec<(u8, u64, u64)> = Vec::new();
        let (start, end) = self.times.unwrap_or((0, 0));
        let mut statistics = Vec::new();
        put_record(&mut statistics, op::STATISTICS, |b| {
            put_u64(b, self.stats.messages);
            put_u16(b, self.stats.schemas);
            put_u32(b, self.stats.channels);
            put_u32(b, self.stats.attachments);
            put_u32(b, self.stats.metadata);
            put_u32(b, self.stats.chunks);
            put_u64(b, start);
            put_u64(b, end);
            let counted: Vec<(u16, u64)> = self
                .channel_messages
                .iter()
                .enumerate()
                .filter(|(_, &n)| n > 0)
                .map(|(c, &n)| (c as u16, n))
                .collect();
            put_u32(b, (counted.len() * 10) as u32);
            for (c, n) in counted {
                put_u16(b, c);
                put_u64(b, n);
            }
        });
        let sections = [
            (op::SCHEMA, std::mem::take(&mut self.schema_records)),
            (op::CHANNEL, std::mem::take(&mut self.channel_records)),
            (op::STATISTICS, statistics),
            (op::CHUNK_INDEX, std::mem::take(&mut self.chunk_indexes)),
            (
                op::ATTACHMENT_INDEX,
                std::mem::take(&mut self.attachment_indexes),
            ),
            (
                op::METADATA_INDEX,
                std::mem::take(&mut self.metadata_indexes),
            ),
        ];
        for (opcode, bytes) in &sections {
            if bytes.is_empty() {
                continue;
            }
            groups.push((*opcode, self.pos, bytes.len() as u64));
            self.emit(bytes)?;
        }
        let summary_offset_start = self.pos;
        self.scratch.clear();
        for (opcode, group_start, group_length) in &groups {
            put_record(&mut self.scratch, op::SUMMARY_OFFSET, |b| {
                b.push(*opcode);
                put_u64(b, *group_start);
                put_u64(b, *group_length);
            });
        }
        self.scratch.push(op::FOOTER);
        put_u64(&mut self.scratch, 8 + 8 + 4);
        put_u64(&mut self.scratch, summary_start);
        put_u64(&mut self.scratch, summary_offset_start);
        self.write_scratch()?;
        let summary_crc = std::mem::replace(&mut self.crc, crc32fast::Hasher::new()).finalize();
        self.scratch.extend_from_slice(&summary_crc.to_le_bytes());
        self.scratch.extend_from_slice(MAGIC);
        self.write_scratch()?;
        self.out.flush()?;
        let McapWriter { out, stats, .. } = self;
        Ok((stats, out))
    }

    fn stop_worker(&mut self) -> io::Result<()> {
        if let Compressor::Worker {
            to_worker, handle, ..
        } = &mut self.compressor
        {
            drop(to_worker.take());
            if let Some(h) = handle.take() {
                h.join()
                    .map_err(|_| io::Error::other("zstd worker panicked"))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mcap::read::Options;

    struct Written {
        bytes: Vec<u8>,
        stats: Stats,
        /// (channel, sequence, log_time, payload)
        messages: Vec<(u16, u32, u64, Vec<u8>)>,
    }

    fn write(worker: bool, chunk_size: u64) -> Written {
        let mut w = McapWriter::new(Vec::new(), "", "test", chunk_size, 3, worker).unwrap();
        let mut messages = Vec::new();
        let s1 = w
            .add_schema("a.A", "jsonschema", b"{\"type\":\"object\"}")
            .unwrap();
        let mut meta = BTreeMap::new();
        meta.insert("k".to_string(), "v".to_string());
        let c1 = w.add_channel(s1, "/a", "json", &meta).unwrap();
        w.attach(5, 6, "x.txt", "text/plain", b"attached bytes")
            .unwrap();
        let mut md = BTreeMap::new();
        md.insert("name".to_string(), "value \"quoted\"".to_string());
        w.metadata("session", &md).unwrap();
        let mut c2 = 0;
        for i in 0..5000u64 {
            if i == 1234 {
                let s2 = w.add_schema("b.B", "jsonschema", b"{}").unwrap();
                c2 = w.add_channel(s2, "/b", "json", &BTreeMap::new()).unwrap();
            }
            let channel = if c2 != 0 && i % 3 == 0 { c2 } else { c1 };
            let payload = format!(
                "{{\"i\":{i},\"pad\":\"{}\"}}",
                "x".repeat((i % 97) as usize)
            );
            let t = 1_000_000 + i * 1000;
            let data = w
                .message(channel, i as u32, t, t, |b| {
                    b.extend_from_slice(payload.as_bytes())
                })
                .unwrap()
                .to_vec();
            assert_eq!(data, payload.as_bytes());
            messages.push((channel, i as u32, t, data));
            if i == 4000 {
                w.metadata("mid", &BTreeMap::new()).unwrap();
            }
        }
        let (stats, bytes) = w.finish().unwrap();
        Written {
            bytes,
            stats,
            messages,
        }
    }

    fn check(written: &Written) {
        let buf = &written.bytes[..];
        // Every message, in order, CRCs of the chunks checked.
        let read: Vec<(u16, u32, u64, Vec<u8>)> =
            mcap::MessageStream::new_with_options(buf, Options::ValidateChunkCrcs.into())
                .unwrap()
                .map(|m| {
                    let m = m.unwrap();
                    assert_eq!(m.log_time, m.publish_time);
                    (m.channel.id, m.sequence, m.log_time, m.data.into_owned())
                })
                .collect();
        assert_eq!(read, written.messages);

        // The summary: statistics, channels, schemas.
        let summary = mcap::Summary::read(buf).unwrap().expect("summary");
        let stats = summary.stats.clone().unwrap();
        assert_eq!(stats.message_count, written.messages.len() as u64);
        assert_eq!(stats.schema_count, 2);
        assert_eq!(stats.channel_count, 2);
        assert_eq!(stats.attachment_count, 1);
        assert_eq!(stats.metadata_count, 2);
        assert_eq!(stats.chunk_count as usize, summary.chunk_indexes.len());
        assert_eq!(stats.chunk_count, written.stats.chunks);
        assert!(stats.chunk_count > 10, "{} chunks", stats.chunk_count);
        assert_eq!(stats.message_start_time, written.messages[0].2);
        assert_eq!(stats.message_end_time, written.messages.last().unwrap().2);
        let mut per_channel = BTreeMap::new();
        for m in &written.messages {
            *per_channel.entry(m.0).or_insert(0u64) += 1;
        }
        assert_eq!(stats.channel_message_counts, per_channel);
        assert_eq!(summary.channels[&1].topic, "/a");
        assert_eq!(summary.channels[&1].metadata["k"], "v");
        assert_eq!(summary.channels[&2].schema.as_ref().unwrap().name, "b.B");

        // Chunk indexes and message indexes lead to every message.
        let mut via_index = Vec::new();
        let mut streamed = 0;
        for ci in &summary.chunk_indexes {
            assert_eq!(ci.compression, "zstd");
            let in_chunk = summary.stream_chunk(buf, ci).unwrap().count();
            streamed += in_chunk;
            if ci.message_index_offsets.is_empty() {
                // Only the chunk holding the first schema and channel (closed by the attachment).
                assert_eq!(in_chunk, 0);
                assert_eq!(ci.message_index_length, 0);
                continue;
            }
            let indexes = summary.read_message_indexes(buf, ci).unwrap();
            let last_index_end = ci.message_index_offsets.values().max().copied().unwrap();
            assert!(
                last_index_end < ci.chunk_start_offset + ci.chunk_length + ci.message_index_length
            );
            assert_eq!(
                ci.chunk_start_offset + ci.chunk_length,
                *ci.message_index_offsets.values().min().unwrap()
            );
            for (channel, entries) in indexes {
                for e in entries {
                    let m = summary.seek_message(buf, ci, &e).unwrap();
                    assert_eq!(m.channel.id, channel.id);
                    assert_eq!(m.log_time, e.log_time);
                    assert!(
                        m.log_time >= ci.message_start_time && m.log_time <= ci.message_end_time
                    );
                    via_index.push((m.channel.id, m.sequence, m.log_time, m.data.into_owned()));
                }
            }
        }
        assert_eq!(streamed, written.messages.len());
        via_index.sort_by_key(|m| m.1);
        assert_eq!(via_index, written.messages);

        // Attachment (its CRC is checked by the reader) and metadata.
        let a = mcap::read::attachment(buf, &summary.attachment_indexes[0]).unwrap();
        assert_eq!(&a.data[..], b"attached bytes");
        assert_eq!((a.log_time, a.create_time, &a.name[..]), (5, 6, "x.txt"));
        let m = mcap::read::metadata(buf, &summary.metadata_indexes[0]).unwrap();
        assert_eq!(m.metadata["name"], "value \"quoted\"");

        // Data-section and summary CRCs.
        let footer = mcap::read::footer(buf).unwrap();
        let footer_at = buf.len() - MAGIC.len() - (1 + 8 + 20);
        let data_end_at = footer.summary_start as usize - (1 + 8 + 4);
        assert_eq!(buf[data_end_at], op::DATA_END);
        let data_crc =
            u32::from_le_bytes(buf[data_end_at + 9..data_end_at + 13].try_into().unwrap());
        assert_eq!(data_crc, crc32fast::hash(&buf[..data_end_at]));
        assert_ne!(data_crc, 0);
        assert_eq!(
            footer.summary_crc,
            crc32fast::hash(&buf[footer.summary_start as usize..footer_at + 1 + 8 + 16])
        );
        // Every summary offset points at its group.
        let mut linear = mcap::read::LinearReader::new(buf).unwrap();
        let mut ops = Vec::new();
        for r in &mut linear {
            ops.push(r.unwrap().opcode());
        }
        assert_eq!(ops.first(), Some(&op::HEADER));
        assert_eq!(ops.last(), Some(&op::FOOTER));
        assert_eq!(ops.iter().filter(|&&o| o == op::SUMMARY_OFFSET).count(), 6);
    }

    #[test]
    fn inline_output_reads_back_with_the_mcap_crate() {
        check(&write(false, 4096));
    }

    #[test]
    fn worker_output_is_identical_to_inline() {
        let a = write(false, 4096);
        let b = write(true, 4096);
        check(&b);
        assert_eq!(a.bytes, b.bytes);
    }

    #[test]
    fn one_big_chunk() {
        let w = write(false, 1 << 30);
        // Two metadata records and the attachment close chunks: 3 chunks.
        assert_eq!(w.stats.chunks, 3);
        let buf = &w.bytes[..];
        let n = mcap::MessageStream::new(buf).unwrap().count();
        assert_eq!(n, 5000);
    }

    #[test]
    fn unknown_channel_is_an_error() {
        let mut w = McapWriter::new(Vec::new(), "", "t", 1024, 3, false).unwrap();
        assert!(w.message(1, 0, 0, 0, |_| {}).is_err());
        assert!(w.message(0, 0, 0, 0, |_| {}).is_err());
    }
}
