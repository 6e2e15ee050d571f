//! Power cut at write N, for many N across a recording (with a split and a
//! stop in it): everything written before the last flush is recovered, and
//! `fsck.fat -n` finds at most the documented damage class.

mod common;

use common::*;
use mb_firmware::logger::Step;
use mb_firmware::queue::BlockTag;
use mb_log::{decode_all, decode_block, Record};
use std::collections::BTreeMap;

/// fsck.fat messages a cut may cause (README "Power-cut guarantees"): the open
/// file's directory entry lags its cluster chain, the FSInfo free count lags
/// the FAT, and clusters allocated after the last flush are unowned.
const ALLOWED_DAMAGE: &[&str] = &[
    "File size is",
    "cluster chain length is",
    "Truncating file to",
    "Free cluster summary wrong",
    "Auto-correcting",
    "Correcting",
    "Reclaimed",
    "unused clusters",
    "Leaving filesystem unchanged",
    "Perform changes",
    "Free cluster summary uninitialized",
    "Reclaim",
    // A cut inside embedded-sdmmc's mkdir of a new session folder: it writes the
    // entry before allocating the folder's cluster. The empty folder is dropped.
    "Start does point to root directory. Deleting dir.",
    "Expected a valid '.' entry in the first slot",
    "Expected a valid '..' entry in the second slot",
    "Creating.",
    // A cut between the writes of FAT copy 1 and copy 2 (embedded-sdmmc writes both).
    "FATs differ but appear to be intact.",
    "Using first FAT.",
];

fn run_recording(img: &std::path::Path, die_at: Option<u64>) -> Rig {
    let mut rig = Rig::new(img);
    rig.record_steps = true;
    rig.card.die_at_write.set(die_at);
    rig.run_until(rig.clock.now() + 300_000);
    rig.acquisition.request_start();
    let t0 = rig.clock.now();
    while rig.clock.now() < t0 + 2_500_000 {
        if !rig.step() {
            return rig;
        }
    }
    rig.acquisition.request_stop();
    while !rig.queue.is_empty()
        || rig.acquisition.recorder().outbox_len() > 0
        || rig.logger.open_file().is_some()
    {
        if !rig.step() {
            return rig;
        }
        if rig.clock.now() > t0 + 6_000_000 {
            break;
        }
    }
    rig
}

/// Records that must survive: per file name, the blocks written up to that
/// file's last successful flush or close.
fn guaranteed(rig: &Rig) -> BTreeMap<String, Vec<Record>> {
    let mut files: BTreeMap<String, Vec<[u8; 512]>> = BTreeMap::new();
    let mut durable: BTreeMap<String, usize> = BTreeMap::new();
    let mut current: Option<String> = None;
    let mut written = 0usize; // index into rig.taken of the next block to be written
    for (step, _taken) in &rig.steps {
        match step {
            Step::Wrote => {
                // Blocks are written in the order taken; FileEnd markers are not blocks.
                while rig
                    .taken
                    .get(written)
                    .is_some_and(|b| b.tag == BlockTag::FileEnd)
                {
                    written += 1;
                }
                let b = &rig.taken[written];
                written += 1;
                if let BlockTag::FileStart { session, split } = b.tag {
                    current = Some(format!("/{session:08}/{:08}.MBL", split + 1));
                }
                if let Some(name) = &current {
                    files.entry(name.clone()).or_default().push(b.data);
                }
            }
            Step::Flushed | Step::Closed | Step::Opened { .. } => {
                // Opened closed the previous file first (successfully, or the step
                // would be Failed): the previous file is durable too.
                for (name, blocks) in &files {
                    durable.insert(name.clone(), blocks.len());
                }
            }
            _ => {}
        }
    }
    files
        .into_iter()
        .map(|(name, blocks)| {
            let n = durable.get(&name).copied().unwrap_or(0);
            let recs = blocks[..n]
                .iter()
                .filter_map(|b| decode_block(b).ok())
                .flat_map(|v| v.records().filter_map(Result::ok).collect::<Vec<_>>())
                .collect();
            (name, recs)
        })
        .collect()
}

#[test]
fn power_cut_at_any_write_keeps_everything_flushed() {
    if !dosfstools() {
        return;
    }
    // 1 s splits: the 2.5 s recording spans three files.
    let config = b"split_s = 1\n";
    let img = make_partition("cut-dry");
    put_root_file(&img, "MBCONFIG.TXT", config);
    let dry = run_recording(&img, None);
    let total_writes = dry.card.writes.get();
    assert!(
        total_writes > 500,
        "a real recording: {total_writes} writes"
    );
    let (code, text) = fsck(&img);
    assert_eq!(code, 0, "uncut recording is clean: {text}");
    drop(dry);
    assert_eq!(read_logs(&img).len(), 3, "the recording split twice");

    let mut cuts: Vec<u64> = (1..=48).map(|i| i * total_writes / 49).collect();
    cuts.extend([1, 2, 3, 5, 8, 13]);
    cuts.sort();
    cuts.dedup();
    let mut damage_seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut guaranteed_total = 0usize;
    let mut recovered_total = 0usize;
    for &n in &cuts {
        let img = make_partition("cut");
        put_root_file(&img, "MBCONFIG.TXT", config);
        let rig = run_recording(&img, Some(n));
        assert!(rig.card.dead.get(), "cut at write {n} happened");
        let must = guaranteed(&rig);
        drop(rig);

        let (code, text) = fsck(&img);
        assert!(code == 0 || code == 1, "fsck.fat failed at cut {n}: {text}");
        for line in text.lines().skip(1) {
            let line = line.trim();
            if line.is_empty() || line.starts_with('/') || line.contains("files,") {
                continue;
            }
            assert!(
                ALLOWED_DAMAGE.iter().any(|a| line.contains(a)),
                "cut at write {n}: unexpected fsck.fat damage: {line}\n{text}"
            );
            let class = line
                .split(|c: char| c.is_ascii_digit())
                .next()
                .unwrap_or("")
                .trim()
                .to_string();
            *damage_seen.entry(class).or_default() += 1;
        }

        let files: BTreeMap<String, Vec<u8>> = read_logs(&img).into_iter().collect();
        let independent: BTreeMap<String, Vec<u8>> = read_logs_fatfs(&img).into_iter().collect();
        assert!(
            files == independent,
            "cut at write {n}: fatfs reads the card differently"
        );
        for (name, want) in &must {
            let got: Vec<Record> = files
                .get(name)
                .map(|d| decode_all(d).records().copied().collect())
                .unwrap_or_default();
            assert!(
                got.len() >= want.len() && got[..want.len()] == want[..],
                "cut at write {n}: {name} recovered {} records, {} were flushed",
                got.len(),
                want.len()
            );
            guaranteed_total += want.len();
            recovered_total += got.len();
        }
    }
    eprintln!(
        "{} cuts; flushed records {guaranteed_total}, recovered {recovered_total}; fsck.fat damage classes: {damage_seen:#?}",
        cuts.len()
    );
    assert!(guaranteed_total > 0);
}
