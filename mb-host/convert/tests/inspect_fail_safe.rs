//! `inspect` lists every fail-safe change the box logged (its `FailSafe` events: class and
//! error IDs), in the report and in its text.

use mb_rides::mb_log::{encode_file, Event, EventCode, FileHeader, Record, RecordKind};

fn fail_safe(t_us: u64, class: u32, errors: u32) -> Record {
    Record::new(
        t_us,
        RecordKind::Event(Event {
            code: EventCode::FailSafe,
            arg0: class,
            arg1: errors,
        }),
    )
}

#[test]
fn inspect_lists_the_logged_fail_safe_changes() {
    let dir = tempfile::tempdir().expect("temp dir");
    let session = dir.path().join("00000001");
    std::fs::create_dir_all(&session).expect("session folder");
    let records = [
        fail_safe(1_000_000, 3, 0b01_0000),
        fail_safe(2_000_000, 4, 0b11_0000),
        fail_safe(3_000_000, 0, 0),
    ];
    let header = FileHeader {
        session: 1,
        ..FileHeader::default()
    };
    let bytes = encode_file(&header, b"", &records).expect("encodes");
    std::fs::write(session.join("00000001.MBL"), bytes).expect("written");

    let report = mb_convert::inspect(&[dir.path()]).expect("inspects");
    let logged: Vec<(u32, Vec<u8>)> = report.sessions[0]
        .fail_safe
        .iter()
        .map(|f| (f.class, f.error_ids.clone()))
        .collect();
    assert_eq!(logged, vec![(3, vec![5]), (4, vec![5, 6]), (0, vec![])]);
    let text = mb_convert::inspect::render_text(&report);
    assert!(text.contains("fail-safe 3"), "{text}");
    assert!(text.contains("class 4 error IDs 5,6"), "{text}");
}
