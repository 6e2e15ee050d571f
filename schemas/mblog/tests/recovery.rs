//! Damage loses only the blocks it touches; the reader resynchronises and says where and why.

mod common;

use common::*;
use mb_log::*;
use proptest::prelude::*;

fn sample_file() -> Built {
    // Config of 700 bytes: two header blocks, then ~12 data blocks.
    let config: Vec<u8> = (0..700u32)
        .map(|i| b"key = value\n"[i as usize % 12])
        .collect();
    let b = build(&sample_header(), &config, &sample_records(300, 11));
    assert_eq!(b.header_blocks, 2);
    assert!(b.blocks() >= 10, "{} blocks", b.blocks());
    b
}

/// Blocks whose bytes differ (two flips of one byte may cancel, zeroing a zero is no damage).
fn changed_blocks(a: &[u8], b: &[u8]) -> std::collections::BTreeSet<usize> {
    a.chunks(512)
        .zip(b.chunks(512))
        .enumerate()
        .filter(|(_, (x, y))| x != y)
        .map(|(i, _)| i)
        .collect()
}

/// Records and issues of a reader that decodes only records of type `only`.
fn read_only_type(input: &[u8], only: u8) -> (Vec<Record>, Vec<Issue>) {
    let mut reader = LogReader::new();
    reader.only_record_type(Some(only));
    let (mut records, mut issues) = (Vec::new(), Vec::new());
    reader.read_slice(input, |ev| match ev {
        ReadEvent::Record(r) => records.push(r),
        ReadEvent::Issue(i) => issues.push(i),
        _ => {}
    });
    (records, issues)
}

fn bad_block_offsets(issues: &[Issue]) -> Vec<u64> {
    issues
        .iter()
        .filter(|i| matches!(i.kind, IssueKind::BadBlock(_)))
        .map(|i| i.offset)
        .collect()
}

#[test]
fn every_truncation_prefix_yields_every_complete_block() {
    let file = sample_file();
    for cut in 0..=file.bytes.len() {
        let prefix = &file.bytes[..cut];
        let complete = cut / 512;
        let log = decode_all(prefix);
        let got: Vec<Record> = log.records().copied().collect();
        assert_eq!(got, file.records_where(|i| i < complete), "cut at {cut}");
        let expected_issues = if cut % 512 == 0 {
            vec![]
        } else {
            vec![Issue {
                offset: (complete * 512) as u64,
                len: (cut % 512) as u64,
                kind: IssueKind::TruncatedTail,
            }]
        };
        assert_eq!(log.issues, expected_issues, "cut at {cut}");
        assert_accounted(cut, &log.issues, &log.stats);
        if complete >= 1 {
            assert_eq!(log.files[0].header, Some(sample_header()), "cut at {cut}");
            assert_eq!(log.files[0].config_ok, complete >= 2, "cut at {cut}");
        }
    }
}

#[test]
fn zero_filled_blocks_are_one_run_and_only_they_are_lost() {
    let file = sample_file();
    let mut bytes = file.bytes.clone();
    bytes[4 * 512..7 * 512].fill(0);
    let log = decode_all(&bytes);
    assert_eq!(
        log.records().copied().collect::<Vec<_>>(),
        file.records_where(|i| !(4..7).contains(&i))
    );
    assert_eq!(
        log.issues,
        vec![
            Issue {
                offset: 2048,
                len: 3 * 512,
                kind: IssueKind::BadBlock(BlockErrorKind::Zero)
            },
            Issue {
                offset: 3584,
                len: 0,
                kind: IssueKind::SequenceGap {
                    expected: 4,
                    found: 7
                }
            },
        ]
    );
    assert_eq!(log.stats.lost_blocks, 3);
    assert_eq!(log.stats.bad_blocks, 3);
}

#[test]
fn erased_tail_after_power_loss_is_reported_once() {
    let file = sample_file();
    let mut bytes = file.bytes.clone();
    bytes.extend(std::iter::repeat_n(0xFF, 64 * 512));
    let log = decode_all(&bytes);
    assert_eq!(
        log.records().copied().collect::<Vec<_>>(),
        file.records_where(|_| true)
    );
    assert_eq!(
        log.issues,
        vec![Issue {
            offset: file.bytes.len() as u64,
            len: 64 * 512,
            kind: IssueKind::BadBlock(BlockErrorKind::Erased)
        }]
    );
}

#[test]
fn torn_write_inside_one_block_loses_that_block() {
    let file = sample_file();
    let mut bytes = file.bytes.clone();
    bytes[5 * 512 + 200..5 * 512 + 512].fill(0); // sector half-written
    let log = decode_all(&bytes);
    assert_eq!(
        log.records().copied().collect::<Vec<_>>(),
        file.records_where(|i| i != 5)
    );
    assert_eq!(bad_block_offsets(&log.issues), vec![5 * 512]);
    assert!(matches!(
        log.issues[0].kind,
        IssueKind::BadBlock(BlockErrorKind::CrcMismatch { .. })
    ));
}

#[test]
fn lost_header_block_leaves_config_incomplete_but_records_intact() {
    let file = sample_file();
    let mut bytes = file.bytes.clone();
    bytes[512 + 100] ^= 0x40;
    let log = decode_all(&bytes);
    assert_eq!(
        log.records().copied().collect::<Vec<_>>(),
        file.records_where(|_| true)
    );
    assert_eq!(log.files.len(), 1);
    assert!(!log.files[0].config_ok);
    assert_eq!(log.files[0].header, Some(sample_header()));

    // Header block 0 lost: records still decode; a gap from seq 0 says one block is missing.
    let mut bytes = file.bytes.clone();
    bytes[30] ^= 1;
    let log = decode_all(&bytes);
    assert_eq!(
        log.records().copied().collect::<Vec<_>>(),
        file.records_where(|_| true)
    );
    assert_eq!(log.files[0].header, None);
    assert!(log.issues.contains(&Issue {
        offset: 512,
        len: 0,
        kind: IssueKind::SequenceGap {
            expected: 0,
            found: 1
        }
    }));
}

#[test]
fn inserted_and_deleted_bytes_lose_only_the_touched_block() {
    let file = sample_file();
    for (at_block, delta) in [
        (3usize, 1i32),
        (3, 37),
        (6, -1),
        (6, -100),
        (2, 511),
        (8, -300),
    ] {
        let mut bytes = file.bytes.clone();
        let at = at_block * 512 + 123;
        if delta > 0 {
            let junk: Vec<u8> = (0..delta).map(|i| (i * 7 + 1) as u8).collect();
            bytes.splice(at..at, junk);
        } else {
            bytes.drain(at..at + (-delta) as usize);
        }
        let (records, issues, stats) = read_chunked(&bytes, &[512]);
        assert_eq!(
            records,
            file.records_where(|i| i != at_block),
            "{at_block} {delta}"
        );
        assert!(
            issues.contains(&Issue {
                offset: ((at_block + 1) as i64 * 512 + delta.max(0) as i64
                    - if delta < 0 { -delta as i64 } else { 0 }) as u64,
                len: 0,
                kind: IssueKind::SequenceGap {
                    expected: at_block as u32,
                    found: at_block as u32 + 1
                }
            }),
            "{at_block} {delta}: {issues:?}"
        );
        assert_accounted(bytes.len(), &issues, &stats);
    }
}

#[test]
fn garbage_after_the_file_keeps_every_record() {
    let file = sample_file();
    let mut x = 0x9E37_79B9u32;
    for extra in [1usize, 3, 511, 512, 513, 4000] {
        let mut bytes = file.bytes.clone();
        bytes.extend((0..extra).map(|_| {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (x >> 24) as u8
        }));
        let log = decode_all(&bytes);
        assert_eq!(
            log.records().copied().collect::<Vec<_>>(),
            file.records_where(|_| true)
        );
        assert!(!log.issues.is_empty());
        assert!(
            log.issues
                .iter()
                .all(|i| i.offset >= file.bytes.len() as u64),
            "{:?}",
            log.issues
        );
        assert_accounted(bytes.len(), &log.issues, &log.stats);
    }
}

#[test]
fn concatenated_files_and_foreign_blocks() {
    let a = sample_file();
    let mut h2 = sample_header();
    h2.split = 3;
    let b = build(&h2, b"x=1\n", &sample_records(100, 5));
    let mut bytes = a.bytes.clone();
    bytes.extend_from_slice(&b.bytes);
    let log = decode_all(&bytes);
    assert!(log.issues.is_empty(), "{:?}", log.issues);
    assert_eq!(log.files.len(), 2);
    assert_eq!(log.files[1].header, Some(h2));
    assert_eq!(log.files[1].offset, a.bytes.len() as u64);
    assert_eq!(log.files[1].records, sample_records(100, 5));

    // A stray data block of file b inside file a is reported and skipped.
    let mut bytes = a.bytes.clone();
    let stray = &b.bytes[512..1024];
    bytes.splice(4 * 512..4 * 512, stray.iter().copied());
    let log = decode_all(&bytes);
    assert_eq!(
        log.records().copied().collect::<Vec<_>>(),
        a.records_where(|_| true)
    );
    assert_eq!(log.issues.len(), 1);
    assert_eq!(log.issues[0].offset, 2048);
    assert!(matches!(
        log.issues[0].kind,
        IssueKind::ForeignBlock { seq: 1, .. }
    ));

    // Stale sectors of another file after the end of this one: one merged issue.
    let mut bytes = a.bytes.clone();
    bytes.extend_from_slice(&b.bytes[512..4 * 512]);
    let log = decode_all(&bytes);
    assert_eq!(
        log.records().copied().collect::<Vec<_>>(),
        a.records_where(|_| true)
    );
    assert_eq!(log.stats.foreign_blocks, 3);
    assert_eq!(
        log.issues,
        vec![Issue {
            offset: a.bytes.len() as u64,
            len: 3 * 512,
            kind: IssueKind::ForeignBlock {
                file_tag: h2.file_tag(),
                seq: 1
            }
        }]
    );
}

#[test]
fn repeated_block_is_reported_as_sequence_going_back() {
    let file = sample_file();
    let mut bytes = file.bytes.clone();
    let dup = bytes[3 * 512..4 * 512].to_vec();
    bytes.splice(5 * 512..5 * 512, dup);
    let log = decode_all(&bytes);
    assert!(log.issues.contains(&Issue {
        offset: 5 * 512,
        len: 0,
        kind: IssueKind::SequenceGap {
            expected: 5,
            found: 3
        }
    }));
    assert_eq!(
        log.issues.len(),
        1,
        "the block after the repeat is in sequence: {:?}",
        log.issues
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn random_byte_flips_lose_only_the_blocks_they_hit(
        flips in prop::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..6),
        chunks in prop::collection::vec(1usize..1500, 1..4),
    ) {
        let file = sample_file();
        let mut bytes = file.bytes.clone();
        for (idx, mask) in &flips {
            let pos = idx.index(bytes.len());
            bytes[pos] ^= mask;
        }
        let hit = changed_blocks(&file.bytes, &bytes);
        let (records, issues, stats) = read_chunked(&bytes, &chunks);
        // Records of a damaged header block are none, so only data blocks matter here.
        prop_assert_eq!(records, file.records_where(|i| !hit.contains(&i)));
        let expected: Vec<u64> = hit.iter().map(|&b| (b * 512) as u64).collect();
        prop_assert_eq!(bad_block_offsets(&issues), expected);
        let last_good = (0..file.blocks()).rev().find(|i| !hit.contains(i)).unwrap_or(0);
        prop_assert_eq!(stats.lost_blocks, hit.iter().filter(|&&b| b < last_good).count() as u64);
        assert_accounted(bytes.len(), &issues, &stats);
    }

    #[test]
    fn a_type_filter_keeps_exactly_the_records_of_a_full_read(
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..6),
        cut in prop::collection::vec((any::<prop::sample::Index>(), 0usize..700), 0..3),
        only in prop::sample::select(vec![
            type_code::CAN, type_code::INJECTION, type_code::IMU, type_code::RTC_SYNC,
        ]),
    ) {
        let file = sample_file();
        let mut bytes = file.bytes.clone();
        for (idx, value) in &flips {
            let pos = idx.index(bytes.len());
            bytes[pos] = *value;
        }
        for (idx, len) in &cut {
            let pos = idx.index(bytes.len());
            let end = (pos + len).min(bytes.len());
            bytes.drain(pos..end);
        }
        let mut full = Vec::new();
        let mut block_issues = Vec::new();
        read_all(&bytes, |ev| match ev {
            ReadEvent::Record(r) if r.kind.type_code() == only => full.push(r),
            ReadEvent::Issue(i) if !matches!(i.kind, IssueKind::BadRecord(e) if e.type_code != only) => {
                block_issues.push(i)
            }
            _ => {}
        });
        let (kept, issues) = read_only_type(&bytes, only);
        prop_assert_eq!(kept, full);
        prop_assert_eq!(issues, block_issues);
    }

    #[test]
    fn zeroed_ranges_lose_only_the_blocks_they_touch(
        start in any::<prop::sample::Index>(),
        len in 1usize..2000,
    ) {
        let file = sample_file();
        let mut bytes = file.bytes.clone();
        let a = start.index(bytes.len());
        let b = (a + len).min(bytes.len());
        bytes[a..b].fill(0);
        let hit = changed_blocks(&file.bytes, &bytes);
        let touched = |i: usize| hit.contains(&i);
        let log = decode_all(&bytes);
        prop_assert_eq!(
            log.records().copied().collect::<Vec<_>>(),
            file.records_where(|i| !touched(i))
        );
        assert_accounted(bytes.len(), &log.issues, &log.stats);
    }
}
