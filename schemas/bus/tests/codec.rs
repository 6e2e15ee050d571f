//! Typed codec: random round trips, canonical encodings, range and value-table checks, and
//! agreement between the typed structs and the generic `signals()` decoder.

mod common;

use common::{arb_message, expected_signals, tolerance};
use proptest::prelude::*;
use scooter_bus::meta::{self, MessageSpec, SignalSpec};
use scooter_bus::*;
use std::collections::BTreeMap;

fn close(spec: &MessageSpec, name: &str, want: f64, got: f64) {
    let s = spec
        .signal(name)
        .unwrap_or_else(|| panic!("{}.{name}", spec.name));
    assert!(
        (want - got).abs() <= tolerance(s, want),
        "{}.{name}: wrote {want}, read {got}",
        spec.name
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn typed_round_trip(m in arb_message()) {
        let frame = m.encode();
        let spec = m.spec();
        prop_assert_eq!(frame.id, spec.id);
        prop_assert_eq!(frame.len, spec.len);
        let back = decode_frame(frame.id, frame.payload()).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(back.id(), m.id());
        for ((name, want), (name2, got)) in expected_signals(&m).into_iter().zip(expected_signals(&back)) {
            prop_assert_eq!(name, name2);
            close(spec, name, want, got);
        }
        // Decoding then encoding reproduces the frame bit for bit.
        prop_assert_eq!(back.encode(), frame);
    }

    #[test]
    fn fields_land_in_their_named_signals(m in arb_message()) {
        let frame = m.encode();
        let spec = m.spec();
        let generic: BTreeMap<&str, f64> = signals(frame.id, frame.payload()).unwrap().collect();
        let expected = expected_signals(&m);
        for (name, want) in &expected {
            let got = *generic.get(name).unwrap_or_else(|| panic!("{} has no {name}", spec.name));
            close(spec, name, *want, got);
        }
        let crc = usize::from(spec.e2e);
        prop_assert_eq!(generic.len(), expected.len() + crc, "every signal mapped to a field");
        if spec.e2e {
            prop_assert_eq!(generic["Crc"], f64::from(frame.data[0]));
            prop_assert!(e2e::verify(spec.id, frame.payload()));
        }
    }

    #[test]
    fn every_valid_raw_frame_round_trips_exactly(
        index in 0..meta::MESSAGES.len(),
        picks in proptest::collection::vec(any::<u64>(), 16),
    ) {
        let spec = meta::MESSAGES[index];
        let mut data = [0u8; 8];
        for (s, pick) in spec.signals.iter().zip(&picks) {
            s.insert_raw(&mut data, valid_raw(s, *pick));
        }
        if spec.e2e {
            e2e::fill_checksum(spec.id, &mut data);
        }
        let m = decode_frame(spec.id, &data).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(m.encode().data, data);
    }

    #[test]
    fn decoding_arbitrary_bytes_never_panics(
        id in prop_oneof![0u16..0x800, select_id()],
        data in proptest::collection::vec(any::<u8>(), 0..12),
    ) {
        let _ = decode_frame(id, &data);
        if let Ok(it) = signals(id, &data) {
            prop_assert_eq!(it.count(), meta::message_by_id(id).unwrap().signals.len());
        }
    }
}

fn select_id() -> impl Strategy<Value = u16> {
    proptest::sample::select(meta::MESSAGES.iter().map(|m| m.id).collect::<Vec<_>>())
}

/// A raw value the typed decoder must accept, chosen by `pick`.
fn valid_raw(s: &SignalSpec, pick: u64) -> i64 {
    if s.choices.is_empty() {
        let span = (s.raw_max() - s.raw_min()) as u64 + 1;
        s.raw_min() + (pick % span) as i64
    } else {
        i64::from(s.choices[(pick % s.choices.len() as u64) as usize].0)
    }
}

fn is_valid(s: &SignalSpec, raw: i64) -> bool {
    let in_range = (s.raw_min()..=s.raw_max()).contains(&raw);
    in_range && (s.choices.is_empty() || s.label(raw).is_some())
}

/// Raw values worth trying for one signal: all of them for narrow fields, the edges otherwise.
fn candidates(s: &SignalSpec) -> Vec<i64> {
    let (lo, hi) = if s.signed {
        (-(1i64 << (s.size - 1)), (1i64 << (s.size - 1)) - 1)
    } else {
        (0, ((1u128 << s.size) - 1) as i64)
    };
    if s.size <= 10 {
        (lo..=hi).collect()
    } else {
        let mut v = vec![
            lo,
            hi,
            s.raw_min(),
            s.raw_max(),
            s.raw_min() - 1,
            s.raw_max() + 1,
            0,
        ];
        v.retain(|r| (lo..=hi).contains(r));
        v
    }
}

#[test]
fn decode_rejects_exactly_the_invalid_raw_values() {
    let mut rejected = 0;
    for spec in meta::MESSAGES {
        for s in spec
            .signals
            .iter()
            .filter(|s| s.name != "Crc" && s.name != "Counter")
        {
            for raw in candidates(s) {
                let mut data = [0u8; 8];
                s.insert_raw(&mut data, raw);
                if spec.e2e {
                    e2e::fill_checksum(spec.id, &mut data);
                }
                let result = decode_frame(spec.id, &data);
                assert_eq!(
                    result.is_ok(),
                    is_valid(s, raw),
                    "{}.{} raw {raw}: {result:?}",
                    spec.name,
                    s.name
                );
                if let Err(err) = result {
                    rejected += 1;
                    let named = matches!(err,
                        DecodeError::OutOfRange { signal, .. } | DecodeError::InvalidEnum { signal, .. }
                        if signal == s.name);
                    assert!(named, "{err:?} names {}", s.name);
                }
            }
        }
    }
    assert!(rejected > 50, "only {rejected} invalid values tried");
}

#[test]
fn wrong_length_and_unknown_id_are_errors() {
    let frame = TpsPosition::default().encode();
    let short = &frame.data[..7];
    assert_eq!(
        TpsPosition::decode(short),
        Err(DecodeError::Length {
            message: "TPS_Position",
            expected: 8,
            actual: 7
        })
    );
    assert!(matches!(
        decode_frame(0x7FF, &frame.data),
        Err(DecodeError::UnknownId { id: 0x7FF })
    ));
    assert!(signals(0x7FF, &frame.data).is_err());
    assert!(signals(frame.id, short).is_err());
    assert!(decode_frame(frame.id, &[0u8; 9]).is_err());
}

#[test]
fn encode_saturates_and_rounds() {
    let cmd = TvaCommand {
        counter: 3,
        request: TvaRequest::Position,
        position_pct: 150.0,
    };
    assert_eq!(
        TvaCommand::decode(&cmd.encode().data).unwrap().position_pct,
        100.0
    );
    let cmd = TvaCommand {
        position_pct: -3.0,
        ..cmd
    };
    assert_eq!(
        TvaCommand::decode(&cmd.encode().data).unwrap().position_pct,
        0.0
    );
    let cmd = TvaCommand {
        position_pct: f32::NAN,
        ..cmd
    };
    assert_eq!(
        TvaCommand::decode(&cmd.encode().data).unwrap().position_pct,
        0.0
    );
    let cmd = TvaCommand {
        position_pct: 12.344,
        ..cmd
    };
    let raw = meta::message_by_name("TVA_Command")
        .unwrap()
        .signal("Position")
        .unwrap()
        .raw(&cmd.encode().data);
    assert_eq!(raw, 1234);
    let tps = TpsPosition {
        channel_a_pct: -12.345,
        channel_b_pct: -60.0,
        ..Default::default()
    };
    let back = TpsPosition::decode(&tps.encode().data).unwrap();
    assert!(
        (back.channel_a_pct + 12.35).abs() < 1e-4,
        "{}",
        back.channel_a_pct
    );
    assert_eq!(back.channel_b_pct, -50.0);
    // Counters wrap into 4 bits.
    let hb = MbHeartbeat {
        counter: 17,
        ..Default::default()
    };
    assert_eq!(MbHeartbeat::decode(&hb.encode().data).unwrap().counter, 1);
}

#[test]
fn known_encoding() {
    // TVA_Command: counter 5 + Close (1 << 4) in byte 1; 42.5 % -> raw 4250 = 0x109A in bytes 2..4.
    let f = TvaCommand {
        counter: 5,
        request: TvaRequest::Close,
        position_pct: 42.5,
    }
    .encode();
    assert_eq!(f.id, 0x101);
    assert_eq!(&f.data[1..], &[0x15, 0x9A, 0x10, 0, 0, 0, 0]);
    // HMI_RtcSet: 2026-12-13 05:00:00 UTC = 1797138000 s = 0x6B1E2650.
    let f = HmiRtcSet {
        unix_time_s: 1_797_138_000,
        milliseconds: 999,
    }
    .encode();
    assert_eq!(f.data, [0x50, 0x26, 0x1E, 0x6B, 0xE7, 0x03, 0, 0]);
}

#[test]
fn active_errors_and_fail_safe_classes() {
    // docs/design.md §3.7 table: (ID, class).
    let table = [(1, 1), (2, 1), (3, 2), (4, 3), (5, 3), (6, 4)];
    for (id, class) in table {
        let e = ErrorId::from_raw(id).unwrap();
        assert_eq!(e.class().raw(), class, "error ID {id}");
        let set = ActiveErrors::empty().with(e);
        assert_eq!(set.bits(), 1 << (id - 1));
        assert_eq!(set.iter().collect::<Vec<_>>(), vec![e]);
    }
    let mut set = ActiveErrors::empty()
        .with(ErrorId::TpsCalibrationRequired)
        .with(ErrorId::HmiCanError);
    assert_eq!(set.highest_class(), FailSafeClass::CruiseDisabled);
    set.insert(ErrorId::TvaError);
    assert_eq!(set.highest_class(), FailSafeClass::EngineShutdown);
    set.remove(ErrorId::TvaError);
    assert!(!set.contains(ErrorId::TvaError));
    assert_eq!(ActiveErrors::empty().highest_class(), FailSafeClass::None);
    assert_eq!(ActiveErrors::from_bits(0x40), None);
    let state = MecuState {
        active_errors: set,
        ..Default::default()
    };
    assert_eq!(
        MecuState::decode(&state.encode().data)
            .unwrap()
            .active_errors,
        set
    );
}

#[test]
fn enum_tables_match_the_metadata() {
    for spec in meta::MESSAGES {
        for s in spec.signals.iter().filter(|s| !s.choices.is_empty()) {
            assert_eq!(
                s.raw_max(),
                i64::from(s.choices.iter().map(|c| c.0).max().unwrap())
            );
            for (raw, name) in s.choices {
                assert_eq!(s.label(i64::from(*raw)), Some(*name));
            }
        }
    }
    for v in TvaError::ALL {
        assert_eq!(TvaError::from_raw(i64::from(v.raw())), Some(*v));
        assert_eq!(TvaError::CHOICES[usize::from(v.raw())].1, v.name());
    }
}

/// Field values of any kind, in range or not: NaN, infinities, huge and negative floats,
/// integers above the signal's width, counters above 15.
#[derive(Debug, Clone)]
struct Wild {
    f: [f32; 4],
    u8s: [u8; 3],
    u16s: [u16; 2],
    u32s: [u32; 2],
    bools: [bool; 2],
    pick: u64,
}

fn wild() -> impl Strategy<Value = Wild> {
    let float = prop_oneof![
        any::<f32>(),
        -200.0f32..7000.0,
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
    ];
    (
        proptest::array::uniform4(float),
        any::<[u8; 3]>(),
        any::<[u16; 2]>(),
        any::<[u32; 2]>(),
        any::<[bool; 2]>(),
        any::<u64>(),
    )
        .prop_map(|(f, u8s, u16s, u32s, bools, pick)| Wild {
            f,
            u8s,
            u16s,
            u32s,
            bools,
            pick,
        })
}

/// One value of a value table, chosen by `pick` (shifted per field so fields differ).
fn pick<T: Copy>(all: &[T], pick: u64, field: u32) -> T {
    all[(pick.rotate_right(5 * field) % all.len() as u64) as usize]
}

/// Every message, its fields filled from `w` (out-of-range values included).
fn wild_messages(w: &Wild) -> Vec<Message> {
    let [f0, f1, f2, f3] = w.f;
    let [b0, b1] = w.bools;
    let p = w.pick;
    let counter = w.u8s[0];
    macro_rules! heartbeat {
        ($t:ident, $field:literal) => {
            $t {
                counter,
                node_state: pick(NodeState::ALL, p, $field),
                uptime_s: w.u16s[0],
                software_major: w.u8s[1],
                software_minor: w.u8s[2],
            }
            .into()
        };
    }
    vec![
        TvaCommand {
            counter,
            request: pick(TvaRequest::ALL, p, 0),
            position_pct: f0,
        }
        .into(),
        TpsPosition {
            counter,
            status: pick(TpsStatus::ALL, p, 1),
            calibration_required: b0,
            grip_position_pct: f0,
            channel_a_pct: f1,
            channel_b_pct: f2,
        }
        .into(),
        TvaPosition {
            counter,
            status: pick(TvaStatus::ALL, p, 2),
            calibration_required: b1,
            position_pct: f3,
            error: pick(TvaError::ALL, p, 3),
        }
        .into(),
        MecuState {
            counter,
            driving_mode: pick(DrivingMode::ALL, p, 4),
            tss_source: pick(TssSource::ALL, p, 5),
            ignition_relay: pick(IgnitionRelay::ALL, p, 6),
            fail_safe_class: pick(FailSafeClass::ALL, p, 7),
            cruise_state: pick(CruiseState::ALL, p, 8),
            active_errors: ActiveErrors::from_bits(w.u8s[1] & ActiveErrors::MASK).unwrap(),
            cruise_set_speed_kmh: f1,
            tss_frequency_hz: f2,
        }
        .into(),
        MecuVelocity {
            counter,
            front_valid: b0,
            rear_valid: b1,
            set_velocity_kmh: f3,
            front_velocity_kmh: f0,
            rear_velocity_kmh: f1,
        }
        .into(),
        HmiCommand {
            counter,
            driving_mode_request: pick(DrivingModeRequest::ALL, p, 9),
            cruise_request: pick(CruiseRequest::ALL, p, 10),
            recording_request: pick(RecordingRequest::ALL, p, 11),
            brake_active: b1,
        }
        .into(),
        heartbeat!(TpsHeartbeat, 12),
        heartbeat!(TvaHeartbeat, 13),
        heartbeat!(MecuHeartbeat, 14),
        heartbeat!(HmiHeartbeat, 15),
        heartbeat!(MbHeartbeat, 16),
        MbStatus {
            recording_state: pick(RecordingState::ALL, p, 17),
            card_state: pick(CardState::ALL, p, 18),
            session: w.u16s[0],
            split: w.u16s[1],
            free_space_mib: w.u32s[0],
        }
        .into(),
        MbStats {
            dropped_records: w.u32s[1],
            longest_write_stall_ms: w.u16s[1],
            queue_fill_pct: w.u8s[2],
        }
        .into(),
        MbEngine {
            engine_speed_rpm: w.u16s[0],
            injection_time_ms: f2,
            fuel_rate_l_per_h: f3,
            ignition_advance_deg: f0,
        }
        .into(),
        HmiRtcSet {
            unix_time_s: w.u32s[0],
            milliseconds: w.u16s[1],
        }
        .into(),
    ]
}

/// What `encode` must put on the bus for a field value: the nearest step, saturated to the
/// DBC range, NaN as the minimum; the alive counter wraps into its 4 bits.
fn saturated(s: &SignalSpec, value: f64) -> f64 {
    if s.name == "Counter" {
        value % 16.0
    } else if value.is_nan() {
        s.min
    } else {
        value.clamp(s.min, s.max)
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// Any field values (out of range, NaN, infinite) encode to a frame that decodes, with
    /// each signal saturated to its range, and that re-encodes bit for bit.
    #[test]
    fn encode_saturates_every_field(w in wild()) {
        let messages = wild_messages(&w);
        prop_assert_eq!(messages.len(), meta::MESSAGES.len());
        for m in messages {
            let spec = m.spec();
            let frame = m.encode();
            let back = decode_frame(frame.id, frame.payload())
                .map_err(|e| TestCaseError::fail(format!("{}: own encoding rejected: {e}", spec.name)))?;
            let generic: BTreeMap<&str, f64> = signals(frame.id, frame.payload()).unwrap().collect();
            for (name, value) in expected_signals(&m) {
                let s = spec.signal(name).unwrap();
                let want = saturated(s, value);
                let got = generic[name];
                prop_assert!(
                    (want - got).abs() <= tolerance(s, want),
                    "{}.{}: field {}, encoded {}, expected {}", spec.name, name, value, got, want
                );
            }
            prop_assert_eq!(back.encode(), frame);
        }
    }
}
