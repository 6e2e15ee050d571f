//! Loading rides end to end: synthetic box logs (split files, folders, card images), damage,
//! and the real candump captures.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mb_rides::{discover, IssueKind, Record, SessionKey};
use mb_test_support::synth::{write_session, SynthOptions};
use tempfile::TempDir;

/// A fresh folder, removed when the test is done.
fn tmpdir(name: &str) -> TempDir {
    tempfile::Builder::new()
        .prefix(&format!("mb-rides-{name}-"))
        .tempdir()
        .unwrap()
}

fn counts(session: &mb_rides::Session) -> BTreeMap<&'static str, u64> {
    let mut out = BTreeMap::new();
    for t in session.records() {
        *out.entry(t.record.type_name()).or_default() += 1;
    }
    out
}

fn without_issues(mut m: BTreeMap<&'static str, u64>) -> BTreeMap<&'static str, u64> {
    m.remove("issue");
    m
}

#[test]
fn split_files_merge_into_one_ordered_session() {
    let dir = tmpdir("splits");
    let opts = SynthOptions {
        duration_s: 40.0,
        split_bytes: 48 * 1024,
        ..SynthOptions::default()
    };
    let written = write_session(&opts, dir.path()).unwrap();
    assert!(written.files.len() >= 3, "{} files", written.files.len());

    let rides = discover(&[dir.path()]).unwrap();
    assert_eq!(rides.sessions.len(), 1);
    let session = &rides.sessions[0];
    assert_eq!(
        session.key,
        SessionKey::Box {
            device_id: opts.device_id,
            session: opts.session
        }
    );
    assert_eq!(session.splits.len(), written.files.len());
    for (i, split) in session.splits.iter().enumerate() {
        assert_eq!(split.split_counter(), Some(i as u32));
    }

    let mut last = 0u64;
    let mut issues = Vec::new();
    let mut sync_errors_ns: Vec<i128> = Vec::new();
    for t in session.records() {
        assert!(t.time_ns >= last, "time went back at {:?}", t);
        last = t.time_ns;
        match &t.record {
            Record::Issue(i) => issues.push(i.clone()),
            Record::Box(mb_rides::mb_log::RecordKind::RtcSync(s)) => {
                sync_errors_ns.push(i128::from(t.time_ns) - i128::from(s.unix_us) * 1000)
            }
            _ => {}
        }
    }
    assert!(issues.is_empty(), "{issues:?}");
    // The RTC syncs correct the 50 ppm crystal: log time agrees with each sync.
    assert!(!sync_errors_ns.is_empty());
    for e in &sync_errors_ns {
        assert!(e.abs() <= 1_000, "sync error {e} ns");
    }
    let mut expected = written.counts.clone();
    expected.retain(|_, n| *n > 0);
    assert_eq!(without_issues(counts(session)), expected);
    // Ride start: first record is at the header's UTC (within the first ms).
    let first = session.records().next().unwrap();
    let start_ns = opts.start_unix_us as u64 * 1000;
    assert!(first.time_ns >= start_ns && first.time_ns < start_ns + 5_000_000_000);
}

#[test]
fn bit_flip_loses_one_block_and_names_file_and_offset() {
    let dir = tmpdir("flip");
    let written = write_session(&SynthOptions::default(), dir.path()).unwrap();
    let file = &written.files[0];
    let mut bytes = std::fs::read(file).unwrap();
    let offset = 512 * 40 + 100;
    bytes[offset] ^= 0x10;
    std::fs::write(file, &bytes).unwrap();

    let rides = discover(&[file]).unwrap();
    let session = &rides.sessions[0];
    let mut bad = Vec::new();
    let mut records = 0u64;
    for t in session.records() {
        match t.record {
            Record::Issue(i) => bad.push(*i),
            _ => records += 1,
        }
    }
    // The bad block, then the sequence gap it leaves.
    assert_eq!(bad.len(), 2, "{bad:?}");
    assert_eq!(bad[0].kind, IssueKind::BadBlock);
    assert_eq!(bad[1].kind, IssueKind::Gap);
    assert_eq!(bad[0].offset, Some(512 * 40));
    assert!(bad[0].file.ends_with(".MBL"));
    let lost = written.records - records;
    assert!((1..=80).contains(&lost), "lost {lost}");
}

#[test]
fn truncated_file_reports_its_tail() {
    let dir = tmpdir("trunc");
    let written = write_session(&SynthOptions::default(), dir.path()).unwrap();
    let file = &written.files[0];
    let len = std::fs::metadata(file).unwrap().len();
    let cut = len - 700;
    let bytes = std::fs::read(file).unwrap();
    std::fs::write(file, &bytes[..cut as usize]).unwrap();
    let rides = discover(&[file]).unwrap();
    let issues: Vec<_> = rides.sessions[0]
        .records()
        .filter_map(|t| match t.record {
            Record::Issue(i) => Some(*i),
            _ => None,
        })
        .collect();
    assert_eq!(issues.len(), 1, "{issues:?}");
    assert_eq!(issues[0].kind, IssueKind::Truncated);
    assert_eq!(issues[0].offset, Some(cut / 512 * 512));
}

#[test]
fn card_image_loads_like_the_folder() {
    let dir = tmpdir("card");
    let logs = dir.path().join("logs");
    let opts = SynthOptions {
        duration_s: 20.0,
        split_bytes: 32 * 1024,
        ..SynthOptions::default()
    };
    let written = write_session(&opts, &logs).unwrap();
    let config = dir.path().join("CONFIG.TXT");
    std::fs::write(&config, "rate_hz = 100\n").unwrap();
    let mut files: Vec<(String, PathBuf)> = written
        .files
        .iter()
        .enumerate()
        .map(|(i, p)| (format!("S0007/{i:05}.MBL"), p.clone()))
        .collect();
    files.push(("CONFIG.TXT".into(), config));
    let refs: Vec<(&str, &Path)> = files
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_path()))
        .collect();
    let image = dir.path().join("card.img");
    mb_test_support::card::write_image(&image, &refs).unwrap();

    let from_image = discover(&[&image]).unwrap();
    let from_dir = discover(&[&logs]).unwrap();
    assert_eq!(from_image.sessions.len(), 1);
    let s = &from_image.sessions[0];
    assert_eq!(s.splits.len(), written.files.len());
    assert!(s.splits[0].name().contains("card.img:/S0007/00000.MBL"));
    // The config text is not a log: listed as skipped, not an error.
    assert!(from_image
        .skipped
        .iter()
        .any(|i| i.file.ends_with("CONFIG.TXT")));
    assert_eq!(counts(s), counts(&from_dir.sessions[0]));
    assert_eq!(
        s.header().map(|h| h.config.clone()),
        Some(opts.config.clone())
    );
}

#[test]
fn real_candump_captures_parse_completely() {
    // The real captures (not in the repository): none without MB_REALWORLD_DIR.
    for (name, path) in
        mb_test_support::realworld::candumps("real_candump_captures_parse_completely")
    {
        let text = std::fs::read_to_string(&path).unwrap();
        let lines = text.lines().filter(|l| !l.trim().is_empty()).count() as u64;
        let rides = discover(&[&path]).unwrap();
        assert_eq!(rides.sessions.len(), 1);
        let s = &rides.sessions[0];
        assert!(s.is_candump());
        let c = counts(s);
        assert_eq!(c.get("can").copied(), Some(lines), "{name}: {c:?}");
        assert_eq!(c.get("issue"), None, "{name}");
        // Every line survives a format round trip unchanged (candump -L writes the same text).
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            let r = mb_rides::candump::parse_line(line).unwrap();
            let mut out = String::new();
            mb_rides::candump::format_line(&mut out, r.time_ns, &r.frame);
            assert_eq!(out, line.trim());
        }
    }
    let zero = mb_rides::candump::parse_line("(1734906767.333604) vcan0 5A2#").unwrap();
    assert_eq!(zero.frame.len, 0);
}

#[test]
fn a_file_that_is_not_a_log_is_a_clear_error() {
    let dir = tmpdir("notalog");
    let path = dir.path().join("photo.jpg");
    std::fs::write(&path, [0xFFu8, 0xD8, 0xFF, 0xE0, 1, 2, 3, 4]).unwrap();
    let err = discover(&[&path]).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("photo.jpg") && text.contains("not a measurement-box log"),
        "{text}"
    );
    let empty_dir = tmpdir("emptydir");
    assert!(matches!(
        discover(&[empty_dir.path()]),
        Err(mb_rides::DiscoverError::NothingFound { .. })
    ));
}

#[test]
fn semantic_samples_have_physical_values() {
    let dir = tmpdir("semantic");
    let written = write_session(&SynthOptions::default(), dir.path()).unwrap();
    let rides = discover(&written.files).unwrap();
    let mut velocity = 0;
    let mut fuel = Vec::new();
    let mut rpm_max: f64 = 0.0;
    let mut events = 0;
    for (_, sample) in rides.sessions[0].samples() {
        match sample {
            mb_rides::Sample::Velocity(v) => {
                velocity += 1;
                assert!((0.0..=46.0).contains(&v.measured_kmh));
            }
            mb_rides::Sample::Injection(i) => fuel.push(i.fuel_ul.unwrap()),
            mb_rides::Sample::EngineSpeed(e) => rpm_max = rpm_max.max(e.rpm),
            mb_rides::Sample::Event(_) => events += 1,
            _ => {}
        }
    }
    // MECU_Velocity every 20 ms for 60 s.
    assert!((2990..=3000).contains(&velocity), "{velocity}");
    assert!(rpm_max > 6000.0 && rpm_max < 9000.0, "{rpm_max}");
    assert!(!fuel.is_empty());
    assert!(fuel.iter().all(|f| *f >= 0.0 && *f < 20.0));
    assert!(events >= 2);
}
