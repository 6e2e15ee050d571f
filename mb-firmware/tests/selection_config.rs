//! CAN selection (filters, prescalers) and the config-file parser.

use mb_firmware::config::{self, ConfigErrorKind};
use mb_firmware::selection::*;

fn std_id(raw: u32) -> CanId {
    CanId::standard(raw)
}

#[test]
fn empty_selection_keeps_everything() {
    let mut sel = CanSelection::all();
    for id in [0, 0x123, 0x7FF] {
        assert!(sel.keep(std_id(id), 0));
    }
    assert!(sel.keep(CanId::extended(0x1234_5678), 0));
}

#[test]
fn accept_range_rejects_the_rest() {
    let mut sel = CanSelection::new(&[Rule {
        ids: IdMatch::Range {
            lo: 0x100,
            hi: 0x1FF,
            extended: false,
        },
        action: Action::Accept(None),
    }])
    .unwrap();
    assert!(sel.keep(std_id(0x100), 0));
    assert!(sel.keep(std_id(0x1FF), 0));
    assert!(!sel.keep(std_id(0x0FF), 0));
    assert!(!sel.keep(std_id(0x200), 0));
    // Same number as an extended id is a different identifier.
    assert!(!sel.keep(CanId::extended(0x150), 0));
}

#[test]
fn first_match_wins_and_reject_only_list_defaults_to_accept() {
    let mut sel = CanSelection::new(&[Rule {
        ids: IdMatch::Mask {
            value: 0x700,
            mask: 0x7F0,
            extended: false,
        },
        action: Action::Reject,
    }])
    .unwrap();
    assert!(!sel.keep(std_id(0x70A), 0));
    assert!(sel.keep(std_id(0x71A), 0));
    assert!(sel.keep(std_id(0x10A), 0));

    let mut sel = CanSelection::new(&[
        Rule {
            ids: IdMatch::Range {
                lo: 0x120,
                hi: 0x12F,
                extended: false,
            },
            action: Action::Reject,
        },
        Rule {
            ids: IdMatch::Range {
                lo: 0x100,
                hi: 0x1FF,
                extended: false,
            },
            action: Action::Accept(None),
        },
    ])
    .unwrap();
    assert!(!sel.keep(std_id(0x125), 0));
    assert!(sel.keep(std_id(0x135), 0));
    assert!(
        !sel.keep(std_id(0x300), 0),
        "an accept list rejects unmatched ids"
    );
}

#[test]
fn count_prescaler_keeps_first_then_every_nth_per_id() {
    let mut sel = CanSelection::new(&[Rule {
        ids: IdMatch::Range {
            lo: 0,
            hi: 0x7FF,
            extended: false,
        },
        action: Action::Accept(Some(Prescaler::Count(4))),
    }])
    .unwrap();
    let mut kept_a = Vec::new();
    let mut kept_b = Vec::new();
    for i in 0..20u64 {
        if sel.keep(std_id(0x10), i) {
            kept_a.push(i);
        }
        if i % 2 == 0 && sel.keep(std_id(0x20), i) {
            kept_b.push(i);
        }
    }
    assert_eq!(kept_a, vec![0, 4, 8, 12, 16]);
    assert_eq!(kept_b, vec![0, 8, 16]);
}

#[test]
fn interval_prescaler_limits_rate_per_id() {
    let mut sel = CanSelection::new(&[Rule {
        ids: IdMatch::Range {
            lo: 0x300,
            hi: 0x300,
            extended: false,
        },
        action: Action::Accept(Some(Prescaler::Interval { us: 100_000 })),
    }])
    .unwrap();
    // A 10 ms message for 1 s, first frame at 5 ms.
    let kept: Vec<u64> = (0..100u64)
        .map(|k| 5_000 + k * 10_000)
        .filter(|&t| sel.keep(std_id(0x300), t))
        .collect();
    assert_eq!(kept.first(), Some(&5_000));
    assert_eq!(kept.len(), 10);
    for w in kept.windows(2) {
        assert!(w[1] - w[0] >= 100_000);
    }
}

#[test]
fn ids_beyond_the_table_are_logged_not_lost() {
    let mut sel = CanSelection::new(&[Rule {
        ids: IdMatch::Range {
            lo: 0,
            hi: 0x7FF,
            extended: false,
        },
        action: Action::Accept(Some(Prescaler::Count(1000))),
    }])
    .unwrap();
    let mut kept = 0;
    for id in 0..(MAX_TRACKED_IDS as u32 + 10) {
        for _ in 0..3 {
            if sel.keep(std_id(id), 0) {
                kept += 1;
            }
        }
    }
    // Each tracked id keeps only its first frame; the 10 untracked keep all 3.
    assert_eq!(kept, MAX_TRACKED_IDS + 30);
    assert_eq!(sel.untracked(), 30);
}

#[test]
fn config_full_file_parses() {
    let text = b"# measurement box\n\
        imu_hz = 500\n\
        engine_every_rev = 2   # every second revolution\n\
        injection = off\n\
        ignition = on\n\
        battery_hz = 5\n\
        rtc_sync_s = 30\n\
        split_mib = 16\n\
        split_s = 0\n\
        can = accept range 0x100-0x1FF\n\
        can = accept id 0x300 every 100ms\n\
        can = accept mask 0x400/0x700 count 10\n\
        can = accept ext range 0x18FF0000-0x18FFFFFF\n";
    let cfg = config::parse(text).unwrap();
    assert_eq!(cfg.imu_hz, 500);
    assert_eq!(cfg.engine_every_rev, 2);
    assert!(!cfg.injection);
    assert!(cfg.ignition);
    assert_eq!(cfg.battery_hz, 5);
    assert_eq!(cfg.rtc_sync_s, 30);
    assert_eq!(cfg.split_bytes, 16 << 20);
    assert_eq!(cfg.split_s, 0);
    assert_eq!(cfg.can.len(), 4);
    assert_eq!(
        cfg.can[1],
        Rule {
            ids: IdMatch::Range {
                lo: 0x300,
                hi: 0x300,
                extended: false
            },
            action: Action::Accept(Some(Prescaler::Interval { us: 100_000 }))
        }
    );
    assert_eq!(
        cfg.can[2].action,
        Action::Accept(Some(Prescaler::Count(10)))
    );
    let mut can = CanSelection::new(&cfg.can).unwrap();
    assert!(can.keep(CanId::extended(0x18FF_0102), 0));
    assert!(!can.keep(std_id(0x500), 0));
}

#[test]
fn config_empty_file_gives_defaults() {
    let cfg = config::parse(b"\n# nothing\n   \n").unwrap();
    let def = config::Config::default();
    assert_eq!(cfg.imu_hz, def.imu_hz);
    assert_eq!(cfg.split_bytes, def.split_bytes);
    assert!(cfg.can.is_empty());
}

fn expect_err(text: &[u8], line: u32, key: &str, kind: ConfigErrorKind) {
    let e = config::parse(text).expect_err("must fail");
    assert_eq!((e.line, e.key.as_str(), e.kind), (line, key, kind), "{e}");
    // The message names the file, line and key.
    let msg = e.to_string();
    assert!(
        msg.contains(config::CONFIG_FILE_NAME) && msg.contains(key),
        "{msg}"
    );
}

#[test]
fn config_errors_name_line_and_key() {
    expect_err(
        b"imu_hz = 200\nimu_hz = 300\n",
        2,
        "imu_hz",
        ConfigErrorKind::BadValue,
    );
    expect_err(
        b"\n\nsplit_mib = 0\n",
        3,
        "split_mib",
        ConfigErrorKind::BadValue,
    );
    expect_err(
        b"split_mib = 5000\n",
        1,
        "split_mib",
        ConfigErrorKind::BadValue,
    );
    expect_err(
        b"imu_hz 200\n",
        1,
        "imu_hz 200",
        ConfigErrorKind::MissingEquals,
    );
    expect_err(
        b"imu_rate = 200\n",
        1,
        "imu_rate",
        ConfigErrorKind::UnknownKey,
    );
    expect_err(
        b"injection = maybe\n",
        1,
        "injection",
        ConfigErrorKind::BadValue,
    );
    expect_err(
        b"battery_hz = -1\n",
        1,
        "battery_hz",
        ConfigErrorKind::BadValue,
    );
    expect_err(
        b"can = accept range 0x200-0x100\n",
        1,
        "can",
        ConfigErrorKind::BadValue,
    );
    expect_err(
        b"can = accept range 0x100-0x800\n",
        1,
        "can",
        ConfigErrorKind::BadValue,
    );
    expect_err(
        b"can = reject id 0x100 count 3\n",
        1,
        "can",
        ConfigErrorKind::BadValue,
    );
    expect_err(
        b"can = accept id 0x100 every 100\n",
        1,
        "can",
        ConfigErrorKind::BadValue,
    );
    expect_err(
        b"can = accept id 0x100 count 3 extra\n",
        1,
        "can",
        ConfigErrorKind::BadValue,
    );
    expect_err(
        b"can = drop id 0x100\n",
        1,
        "can",
        ConfigErrorKind::BadValue,
    );
    let many: String = (0..=MAX_RULES)
        .map(|i| format!("can = accept id {i}\n"))
        .collect();
    expect_err(
        many.as_bytes(),
        MAX_RULES as u32 + 1,
        "can",
        ConfigErrorKind::TooManyRules,
    );
    expect_err(
        b"imu_hz = 200\n\xff\xfe = 1\n",
        2,
        "",
        ConfigErrorKind::NotText,
    );
    expect_err(
        &vec![b'#'; config::MAX_CONFIG_BYTES + 1],
        0,
        "",
        ConfigErrorKind::TooLarge,
    );
}

#[test]
fn config_parser_never_panics_on_garbage() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_pcg::Pcg32::seed_from_u64(7);
    let alphabet = b"=#\n ab0x1F-/ acceptrejectmaskrangeidextcountevery ms imu_hz can split_mib";
    for _ in 0..5000 {
        let len = rng.random_range(0..200);
        let text: Vec<u8> = (0..len)
            .map(|_| alphabet[rng.random_range(0..alphabet.len())])
            .collect();
        let _ = config::parse(&text);
    }
}
