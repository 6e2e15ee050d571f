//! The measurement box's full load, metered: what the logger costs per record.
//!
//! Full load (mb-firmware/README.md, "Queue sizing"): the 500 kbit/s bus 100 % loaded with
//! DLC-0 frames back to back (47 bits without stuffing = 94 µs each, 10 638 frames/s, the most
//! records per second), the engine at 10 000 rpm on a 24-1 wheel (one engine-speed record and
//! one spark per revolution, an injection every other one), the IMU at 200 Hz and the battery
//! at its default 10 Hz: [`FULL_LOAD_RECORDS_PER_S`] records/s.
//!
//! Two paths are metered:
//! * [`blockwriter_full_load`]: the `mb-log` encoder alone (`BlockWriter::push`, sealing and
//!   CRC of every block included), fed that record mix;
//! * [`acquisition_full_load`]: the box's whole acquisition side (`mb_firmware::acquisition::Acquisition`:
//!   CAN selection, crank/injection/ignition decoding, the IMU complementary filter, the
//!   recorder, the block queue, `poll` every millisecond), fed the raw inputs. The SD writer's
//!   side (popping the queue) runs between the metered calls, unmetered.

use mb_firmware::acquisition::{Acquisition, LoggerView};
use mb_firmware::engine::TriggerWheel;
use mb_firmware::imu::{ImuSample as ImuInput, G};
use mb_firmware::logger::CardStatus;
use mb_firmware::queue::{BlockQueue, BlockSource};
use mb_firmware::time::UtcClock;
use mb_log::{
    BatteryVoltage, BlockWriter, CanFrame, Direction, EngineSpeed, FileHeader, IgnitionEvent,
    ImuSample, InjectionPulse, Record, RecordKind,
};

use crate::{CallCost, Meter};

/// CAN frames per second at 100 % load of DLC-0 frames (2 µs per bit, 47 bits).
pub const CAN_FRAMES_PER_S: u32 = 10_638;
/// Engine speed for the full load.
pub const RPM: u32 = 10_000;
/// Records per second at full load: CAN + engine speed + ignition + injection + IMU +
/// battery = 10 638 + 166 + 166 + 83 + 200 + 10.
pub const FULL_LOAD_RECORDS_PER_S: u32 =
    CAN_FRAMES_PER_S + RPM / 60 + RPM / 60 + RPM / 120 + 200 + 10;

const CAN_PERIOD_NS: u64 = 94_000;
const REV_NS: u64 = 60_000_000_000 / RPM as u64;
const IMU_PERIOD_NS: u64 = 5_000_000;
const BATTERY_PERIOD_NS: u64 = 100_000_000;

/// What a full-load run did and cost.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct LoadCost {
    pub seconds: u32,
    /// Records that went into blocks.
    pub records: u64,
    /// Sealed blocks.
    pub blocks: u64,
    pub dropped: u64,
    /// Metered calls (one per record pushed, or one per Acquisition entry-point call).
    pub calls: CallCost,
}

/// The record mix of the full load, in time order: record `i` of `n` sources merged by time.
struct RecordMix {
    next_ns: [u64; 6],
    seq: u32,
}

impl RecordMix {
    const PERIODS: [u64; 6] = [
        CAN_PERIOD_NS,
        REV_NS,
        REV_NS,
        2 * REV_NS,
        IMU_PERIOD_NS,
        BATTERY_PERIOD_NS,
    ];

    fn new() -> Self {
        Self {
            // Staggered phases, as independent sources would be.
            next_ns: [0, 1_000_000, 3_000_000, 2_000_000, 500_000, 700_000],
            seq: 0,
        }
    }

    fn next(&mut self) -> Record {
        let mut k = 0;
        for (i, &t) in self.next_ns.iter().enumerate() {
            if t < self.next_ns[k] {
                k = i;
            }
        }
        let t_ns = self.next_ns[k];
        self.next_ns[k] += Self::PERIODS[k];
        self.seq = self.seq.wrapping_add(1);
        let s = self.seq;
        let kind = match k {
            0 => RecordKind::Can(
                CanFrame::new(0x400 + s % 0x3FF, false, &[], Direction::Rx).unwrap_or_default(),
            ),
            1 => RecordKind::EngineSpeed(EngineSpeed {
                rev_period_us: (REV_NS / 1000) as u32,
            }),
            2 => RecordKind::Ignition(IgnitionEvent {
                advance_ddeg: 100,
                dwell_us: 2000,
            }),
            3 => RecordKind::Injection(InjectionPulse { width_us: 3000 }),
            4 => RecordKind::Imu(ImuSample {
                accel_cms2: [30, -20, 981],
                gyro_ddps: [1, 0, -1],
                roll_cdeg: 12,
                pitch_cdeg: -3,
                long_accel_cms2: 30,
            }),
            _ => RecordKind::Battery(BatteryVoltage { millivolts: 13_800 }),
        };
        Record::new(10_000_000 + t_ns / 1000, kind)
    }
}

/// `mb-log`'s encoder at full load for `seconds` of records: one metered call per push.
pub fn blockwriter_full_load(meter: &mut impl Meter, seconds: u32) -> LoadCost {
    let mut writer = BlockWriter::new(0x1234_5678, 1);
    let mut mix = RecordMix::new();
    let mut cost = LoadCost {
        seconds,
        ..LoadCost::default()
    };
    let n = u64::from(FULL_LOAD_RECORDS_PER_S) * u64::from(seconds);
    let mut check = 0u32;
    for _ in 0..n {
        let record = mix.next();
        let before = meter.instructions();
        let sealed = writer.push(&record);
        cost.calls.add(meter.instructions().saturating_sub(before));
        match sealed {
            Ok(Some(block)) => {
                cost.blocks += 1;
                // Keep the block "used" so the seal cannot be optimised away.
                check ^= u32::from_le_bytes([block[508], block[509], block[510], block[511]]);
            }
            Ok(None) => {}
            Err(_) => cost.dropped += 1,
        }
        cost.records += 1;
    }
    if writer.flush().is_some() {
        cost.blocks += 1;
    }
    core::hint::black_box(check);
    cost
}

fn template() -> FileHeader {
    FileHeader {
        device_id: 0xB0C5,
        session: 1,
        ..FileHeader::default()
    }
}

/// The raw inputs of the box at full load, in time order per source.
struct Inputs {
    can_next_ns: u64,
    can_seq: u32,
    tooth_k: u64,
    spark_ns: Option<u64>,
    imu_next_ns: u64,
    battery_next_ns: u64,
    inj_open: bool,
}

/// The box's acquisition side at full load for `seconds` (after a 0.3 s start-up with the engine
/// running and no recording): one metered call per entry-point call, the queue drained every
/// millisecond as a writer keeping up would.
pub fn acquisition_full_load(
    meter: &mut impl Meter,
    queue: &mut BlockQueue,
    seconds: u32,
) -> LoadCost {
    let start_us = 1_000_000u64;
    let mut acquisition = Acquisition::new(
        template(),
        TriggerWheel::KISBEE_24_1,
        UtcClock::from_rtc(1_797_141_600, 0, start_us),
    );
    let logger = LoggerView {
        card: CardStatus::Ready,
        next_session: Some(1),
        free_bytes: 16 << 30,
        stalled_for_us: 0,
        longest_write_us: 0,
    };
    let mut inputs = Inputs {
        can_next_ns: start_us * 1000,
        can_seq: 0,
        tooth_k: 0,
        spark_ns: None,
        imu_next_ns: start_us * 1000,
        battery_next_ns: start_us * 1000,
        inj_open: false,
    };
    let tooth_ns = REV_NS / 24;
    let ns_per_deg = REV_NS / 360;
    let record_from_us = start_us + 300_000;
    let end_us = record_from_us + u64::from(seconds) * 1_000_000;
    let mut cost = LoadCost {
        seconds,
        ..LoadCost::default()
    };
    let mut metered = CallCost::default();
    let mut popped = 0u64;
    let mut requested = false;
    macro_rules! metered {
        ($e:expr) => {{
            let before = meter.instructions();
            let r = $e;
            metered.add(meter.instructions().saturating_sub(before));
            r
        }};
    }
    let mut now_us = start_us;
    while now_us < end_us {
        let now_ns = now_us * 1000;
        if now_us >= record_from_us && !requested {
            acquisition.request_start();
            requested = true;
        }
        while inputs.can_next_ns <= now_ns {
            let t = inputs.can_next_ns / 1000;
            let frame = CanFrame::new(0x400 + inputs.can_seq % 0x3FF, false, &[], Direction::Rx)
                .unwrap_or_default();
            inputs.can_seq = inputs.can_seq.wrapping_add(1);
            metered!(acquisition.on_can(queue, t, &frame));
            inputs.can_next_ns += CAN_PERIOD_NS;
        }
        loop {
            let t_ns = start_us * 1000 + inputs.tooth_k * tooth_ns;
            if t_ns > now_ns {
                break;
            }
            let pos = inputs.tooth_k % 24;
            if let Some(s) = inputs.spark_ns {
                if s < t_ns {
                    metered!(acquisition.on_spark(queue, s / 1000, 2000));
                    inputs.spark_ns = None;
                }
            }
            if pos != 23 {
                metered!(acquisition.on_tooth(queue, t_ns / 1000));
            }
            if pos == 3 {
                // Spark 10 deg before TDC (TDC 60 deg after tooth 0).
                inputs.spark_ns = Some(t_ns + 5 * ns_per_deg);
            }
            if pos == 12 && (inputs.tooth_k / 24) % 2 == 0 {
                metered!(acquisition.on_injector(queue, t_ns / 1000, true));
                inputs.inj_open = true;
            }
            if pos == 20 && inputs.inj_open {
                metered!(acquisition.on_injector(queue, t_ns / 1000, false));
                inputs.inj_open = false;
            }
            inputs.tooth_k += 1;
        }
        while inputs.imu_next_ns <= now_ns {
            let s = ImuInput {
                accel: [0.3, -0.2, G],
                gyro: [0.01, 0.0, -0.02],
            };
            metered!(acquisition.on_imu(queue, inputs.imu_next_ns / 1000, &s));
            inputs.imu_next_ns += IMU_PERIOD_NS;
        }
        while inputs.battery_next_ns <= now_ns {
            metered!(acquisition.on_battery(queue, inputs.battery_next_ns / 1000, 2800));
            inputs.battery_next_ns += BATTERY_PERIOD_NS / 10;
        }
        let _ = metered!(acquisition.poll(queue, now_us, &logger));
        // The SD writer keeps up (unmetered).
        while queue.pop().is_some() {
            popped += 1;
        }
        now_us += 1000;
    }
    cost.records = acquisition.recorder().records_accepted();
    cost.blocks = acquisition.recorder().blocks_queued();
    cost.dropped = acquisition.recorder().dropped_total();
    cost.calls = metered;
    core::hint::black_box(popped);
    cost
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::NoMeter;

    #[test]
    fn full_load_arithmetic() {
        assert_eq!(FULL_LOAD_RECORDS_PER_S, 11_263);
        // 47 bits at 2 µs.
        assert_eq!(1_000_000_000 / CAN_PERIOD_NS, u64::from(CAN_FRAMES_PER_S));
    }

    #[test]
    fn record_mix_has_the_full_load_rates() {
        let mut mix = RecordMix::new();
        let mut counts = [0u32; 6];
        let mut last = 0;
        loop {
            let r = mix.next();
            assert!(r.t_us >= last, "time order");
            last = r.t_us;
            if r.t_us >= 11_000_000 {
                break;
            }
            let k = match r.kind {
                RecordKind::Can(_) => 0,
                RecordKind::EngineSpeed(_) => 1,
                RecordKind::Ignition(_) => 2,
                RecordKind::Injection(_) => 3,
                RecordKind::Imu(_) => 4,
                _ => 5,
            };
            counts[k] += 1;
        }
        // Sources started at 0, 1, 3, 2, 0.5 and 0.7 ms: CAN 0..=10 638, speed 1 + 6k ms,
        // spark 3 + 6k ms, injection 2 + 12k ms, IMU every 5 ms, battery every 100 ms.
        assert_eq!(counts, [10_639, 167, 167, 84, 200, 10]);
    }

    #[test]
    fn blockwriter_load_fills_blocks_without_errors() {
        let c = blockwriter_full_load(&mut NoMeter, 1);
        assert_eq!(c.records, u64::from(FULL_LOAD_RECORDS_PER_S));
        assert_eq!(c.dropped, 0);
        // 12-byte DLC-0 records, 484 payload bytes: about 40 per block.
        assert!((270..300).contains(&c.blocks), "{c:?}");
        assert_eq!(c.calls.calls, c.records);
    }

    #[test]
    fn acquisition_load_logs_every_input_and_drops_nothing() {
        let mut queue = BlockQueue::new();
        let c = acquisition_full_load(&mut NoMeter, &mut queue, 1);
        assert_eq!(c.dropped, 0, "{c:?}");
        // Every full-load record of one second, give or take the revolutions before crank
        // sync after the start, and the RTC sync records.
        let expected = u64::from(FULL_LOAD_RECORDS_PER_S);
        assert!(
            c.records + 30 >= expected && c.records <= expected + 30,
            "{} records, expected about {expected}",
            c.records
        );
        assert!(c.blocks > 250, "{c:?}");
    }
}
