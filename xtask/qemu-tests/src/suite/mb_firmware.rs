//! `mb-firmware` on the target: the IMU complementary filter (libm's f32 trigonometry on the
//! M4F), and the recorder from records to mb-log blocks through the RAM queue.

use mb_firmware::imu::{Attitude, ComplementaryFilter, ImuSample, G};
use mb_firmware::queue::{BlockQueue, BlockSource, BlockTag};
use mb_firmware::recorder::{Recorder, SplitPolicy, StopReason};
use mb_log::{
    BatteryVoltage, CanFrame, Direction, FileHeader, LogReader, ReadEvent, Record, RecordKind,
    RtcAnchor,
};

use super::TargetTest;
use crate::cost;

pub static TESTS: &[TargetTest] = &[
    TargetTest {
        name: "mb_firmware::imu::static_tilt_is_found_and_held",
        run: static_tilt_is_found_and_held,
    },
    TargetTest {
        name: "mb_firmware::imu::gyro_bias_error_is_bounded_by_tau",
        run: gyro_bias_error_is_bounded_by_tau,
    },
    TargetTest {
        name: "mb_firmware::imu::constant_rotation_is_tracked",
        run: constant_rotation_is_tracked,
    },
    TargetTest {
        name: "mb_firmware::imu::hard_braking_does_not_tilt_the_estimate",
        run: hard_braking_does_not_tilt_the_estimate,
    },
    TargetTest {
        name: "mb_firmware::imu::accel_weight_ramps_between_thresholds",
        run: accel_weight_ramps_between_thresholds,
    },
    TargetTest {
        name: "mb_firmware::recorder::records_reach_the_queue_as_readable_blocks",
        run: records_reach_the_queue_as_readable_blocks,
    },
    TargetTest {
        name: "mb_firmware::acquisition::full_load_second_drops_nothing",
        run: full_load_second_drops_nothing,
    },
];

const DT: f32 = 1.0 / 200.0;

/// Specific force of a vehicle at rest with the given roll and pitch (ISO 8855).
fn gravity_at(roll: f32, pitch: f32) -> [f32; 3] {
    [
        -G * libm::sinf(pitch),
        G * libm::sinf(roll) * libm::cosf(pitch),
        G * libm::cosf(roll) * libm::cosf(pitch),
    ]
}

fn at_rest(accel: [f32; 3], gyro: [f32; 3]) -> ImuSample {
    ImuSample { accel, gyro }
}

fn static_tilt_is_found_and_held() {
    for (roll_d, pitch_d) in [
        (0.0f32, 0.0f32),
        (10.0, 0.0),
        (0.0, 8.0),
        (-25.0, -5.0),
        (40.0, 15.0),
    ] {
        let (roll, pitch) = (roll_d.to_radians(), pitch_d.to_radians());
        let mut f = ComplementaryFilter::new(1.0);
        let mut a = Attitude::default();
        for _ in 0..400 {
            a = f.update(&at_rest(gravity_at(roll, pitch), [0.0; 3]), DT);
        }
        let (r, p) = (a.roll_rad.to_degrees(), a.pitch_rad.to_degrees());
        assert!((r - roll_d).abs() < 0.05, "roll {r} vs {roll_d}");
        assert!((p - pitch_d).abs() < 0.05, "pitch {p} vs {pitch_d}");
        assert!(a.accel_long.abs() < 0.01, "at rest: {}", a.accel_long);
        assert_eq!(a.accel_weight, 1.0);
    }
}

fn gyro_bias_error_is_bounded_by_tau() {
    // A 0.5 deg/s roll-rate bias at rest: the error settles near bias * tau.
    let bias = 0.5f32.to_radians();
    for tau in [0.5f32, 1.0, 2.0] {
        let mut f = ComplementaryFilter::new(tau);
        let mut a = Attitude::default();
        for _ in 0..(200.0 * tau * 10.0) as usize {
            a = f.update(&at_rest(gravity_at(0.0, 0.0), [bias, 0.0, 0.0]), DT);
        }
        let expect = bias.to_degrees() * tau;
        let got = a.roll_rad.to_degrees();
        assert!(
            (got - expect).abs() < 0.05 * expect + 0.01,
            "tau {tau}: {got}"
        );
    }
}

fn constant_rotation_is_tracked() {
    let rate = 15.0f32.to_radians();
    let mut f = ComplementaryFilter::new(1.0);
    let mut roll = 0.0f32;
    let mut worst = 0.0f32;
    for _ in 0..400 {
        roll += rate * DT;
        let a = f.update(&at_rest(gravity_at(roll, 0.0), [rate, 0.0, 0.0]), DT);
        worst = worst.max((a.roll_rad - roll).abs());
    }
    assert!(roll.to_degrees() > 29.9);
    assert!(
        worst.to_degrees() < 0.2,
        "tracking error {}",
        worst.to_degrees()
    );
    // Accelerometer gated out (1.5 g): the gyro integral alone, exact.
    let mut f = ComplementaryFilter::new(1.0);
    f.update(&at_rest(gravity_at(0.0, 0.0), [0.0; 3]), DT);
    let mut a = Attitude::default();
    for _ in 0..200 {
        a = f.update(
            &at_rest([0.0, 0.0, 1.5 * G], [0.0, 10.0f32.to_radians(), 0.0]),
            DT,
        );
    }
    assert_eq!(a.accel_weight, 0.0);
    assert!(
        (a.pitch_rad.to_degrees() - 10.0).abs() < 0.01,
        "pitch {}",
        a.pitch_rad.to_degrees()
    );
}

fn hard_braking_does_not_tilt_the_estimate() {
    let mut f = ComplementaryFilter::new(1.0);
    for _ in 0..200 {
        f.update(&at_rest(gravity_at(0.0, 0.0), [0.0; 3]), DT);
    }
    let braking = [-0.6 * G, 0.0, G];
    let (_, naive_pitch) = ComplementaryFilter::accel_attitude(braking);
    assert!(naive_pitch.to_degrees() > 30.0);
    let mut worst = 0.0f32;
    let mut a = Attitude::default();
    for _ in 0..400 {
        a = f.update(&at_rest(braking, [0.0; 3]), DT);
        worst = worst.max(a.pitch_rad.abs());
    }
    assert_eq!(a.accel_weight, 0.0);
    assert!(
        worst.to_degrees() < 0.01,
        "pitch moved {}",
        worst.to_degrees()
    );
    assert!((a.accel_long + 0.6 * G).abs() < 0.01, "{}", a.accel_long);
}

fn accel_weight_ramps_between_thresholds() {
    assert_eq!(ComplementaryFilter::accel_weight([0.0, 0.0, G]), 1.0);
    assert_eq!(ComplementaryFilter::accel_weight([0.0, 0.0, 1.2 * G]), 0.0);
    assert_eq!(ComplementaryFilter::accel_weight([0.0, 0.0, 0.8 * G]), 0.0);
    let mid = ComplementaryFilter::accel_weight([0.0, 0.0, 1.1 * G]);
    assert!((mid - 0.5).abs() < 1e-3, "{mid}");
}

/// Sample record `i` of the recorder test.
fn sample(i: u32) -> Record {
    let t = 2_000_000 + u64::from(i) * 250;
    let kind = if i % 4 == 3 {
        RecordKind::Battery(BatteryVoltage {
            millivolts: 12_000 + i as u16,
        })
    } else {
        let data = i.to_le_bytes();
        RecordKind::Can(
            CanFrame::new(
                0x100 + i % 0x600,
                false,
                &data[..(i % 5) as usize],
                Direction::Rx,
            )
            .unwrap_or_default(),
        )
    };
    Record::new(t, kind)
}

fn records_reach_the_queue_as_readable_blocks() {
    const N: u32 = 2_000;
    let mut recorder = Recorder::new(
        FileHeader {
            device_id: 7,
            ..FileHeader::default()
        },
        SplitPolicy {
            max_bytes: 1 << 30,
            max_duration_us: 0,
        },
    );
    let mut queue = BlockQueue::new();
    let mut reader = LogReader::new();
    let (mut blocks, mut next, mut bad, mut events, mut file_end) = (0u32, 0u32, 0u32, 0u32, false);
    let mut take = |queue: &mut BlockQueue, reader: &mut LogReader| {
        while let Some(block) = queue.pop() {
            if block.tag == BlockTag::FileEnd {
                file_end = true;
                continue;
            }
            blocks += 1;
            let mut rest: &[u8] = &block.data;
            while !rest.is_empty() {
                let n = reader.feed(rest);
                rest = &rest[n..];
                while let Some(ev) = reader.next_event() {
                    match ev {
                        ReadEvent::Record(r) => match r.kind {
                            RecordKind::Event(_) => events += 1,
                            _ => {
                                if r != sample(next) {
                                    bad += 1;
                                }
                                next += 1;
                            }
                        },
                        ReadEvent::Issue(_) => bad += 1,
                        _ => {}
                    }
                }
            }
        }
    };
    recorder.start(
        &mut queue,
        1,
        RtcAnchor {
            unix_us: 1_797_141_600_000_000,
            mono_us: 2_000_000,
            valid: true,
        },
    );
    for i in 0..N {
        recorder.emit(&mut queue, sample(i));
        if i % 64 == 0 {
            take(&mut queue, &mut reader);
        }
    }
    recorder.stop(&mut queue, 2_000_000 + u64::from(N) * 250, StopReason::Hmi);
    take(&mut queue, &mut reader);
    assert_eq!(bad, 0, "records in order and intact, no read issues");
    assert_eq!(next, N, "every record came back");
    assert_eq!(events, 2, "recording start and stop events");
    assert!(file_end);
    assert_eq!(recorder.dropped_total(), 0);
    assert!(recorder.records_accepted() >= u64::from(N));
    assert!(blocks > 40, "{blocks} blocks");
}

fn full_load_second_drops_nothing() {
    let mut queue = BlockQueue::new();
    let c = cost::acquisition_full_load(&mut crate::NoMeter, &mut queue, 1);
    assert_eq!(c.dropped, 0, "{c:?}");
    let expected = u64::from(cost::FULL_LOAD_RECORDS_PER_S);
    assert!(
        c.records + 30 >= expected && c.records <= expected + 30,
        "{} records, expected about {expected}",
        c.records
    );
}
