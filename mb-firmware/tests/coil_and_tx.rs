//! The coil line (charging edge, cut) becomes ignition records with their measured dwell, and
//! `can_tx = on` logs the box's own MB_* frames as sent; without it they stay out of the log.

use mb_firmware::acquisition::{Acquisition, LoggerView};
use mb_firmware::config::{self, Config};
use mb_firmware::engine::{CoilDecoder, Spark, TriggerWheel};
use mb_firmware::logger::{CardStatus, ConfigLoad};
use mb_firmware::queue::{BlockSink, QueuedBlock};
use mb_firmware::time::UtcClock;
use mb_log::{decode_all, Direction, FileHeader, Record, RecordKind};
use scooter_bus::{HmiCommand, MbHeartbeat, RecordingRequest};

/// Keeps every block; the card never refuses one.
#[derive(Default)]
struct Blocks(Vec<QueuedBlock>);

impl BlockSink for Blocks {
    fn try_push(&mut self, block: QueuedBlock) -> Result<(), QueuedBlock> {
        self.0.push(block);
        Ok(())
    }
    fn free_slots(&self) -> usize {
        64
    }
    fn capacity_slots(&self) -> usize {
        64
    }
}

fn view() -> LoggerView {
    LoggerView {
        card: CardStatus::Ready,
        next_session: Some(1),
        free_bytes: 1 << 30,
        stalled_for_us: 0,
        longest_write_us: 0,
    }
}

fn records(blocks: &Blocks) -> Vec<Record> {
    let bytes: Vec<u8> = blocks.0.iter().flat_map(|b| b.data).collect();
    decode_all(&bytes)
        .files
        .into_iter()
        .flat_map(|f| f.records)
        .collect()
}

/// A box with `text` as its card config, recording from t = 0.
fn recording_box(text: &str, sink: &mut Blocks) -> Acquisition {
    let mut acq = Acquisition::new(
        FileHeader::default(),
        TriggerWheel::KISBEE_24_1,
        UtcClock::from_rtc(1_750_000_000, 0, 0),
    );
    let mut bytes = heapless::Vec::new();
    let _ = bytes.extend_from_slice(text.as_bytes());
    acq.apply_config(ConfigLoad {
        result: config::parse(text.as_bytes()).map(Some),
        text: bytes,
    });
    let start = HmiCommand {
        recording_request: RecordingRequest::Start,
        ..HmiCommand::default()
    }
    .encode();
    let frame =
        mb_log::CanFrame::new(u32::from(start.id), false, start.payload(), Direction::Rx).unwrap();
    acq.on_can(sink, 0, &frame);
    acq.poll(sink, 1_000, &view());
    assert!(acq.recorder().is_recording());
    acq
}

#[test]
fn coil_decoder_measures_dwell_and_tolerates_a_missing_charge_edge() {
    let mut d = CoilDecoder::new();
    assert_eq!(d.on_edge(1_000, true), None);
    // A second charging edge does not restart the dwell.
    assert_eq!(d.on_edge(1_500, true), None);
    assert_eq!(
        d.on_edge(4_200, false),
        Some(Spark {
            t_us: 4_200,
            dwell_us: 3_200
        })
    );
    // A cut without a charging edge before it: a spark of unknown dwell.
    assert_eq!(
        d.on_edge(9_000, false),
        Some(Spark {
            t_us: 9_000,
            dwell_us: 0
        })
    );
    // A stuck line saturates the field.
    assert_eq!(d.on_edge(10_000, true), None);
    assert_eq!(
        d.on_edge(200_000, false).map(|s| s.dwell_us),
        Some(u16::MAX)
    );
}

#[test]
fn coil_edges_become_ignition_records_with_their_dwell() {
    let mut sink = Blocks::default();
    let mut acq = recording_box("ignition = on\n", &mut sink);
    // 6000 rpm: 10 ms per revolution, 24-1 wheel (tooth 23 missing), TDC 60 deg after tooth 0.
    let tooth_us = 10_000 / 24;
    let mut t = 10_000u64;
    let mut sparks = Vec::new();
    for rev in 0..20u64 {
        for tooth in 0..24u64 {
            let edge = t + tooth * tooth_us;
            if tooth != 23 {
                acq.on_tooth(&mut sink, edge);
            }
            // Spark 10 deg before TDC (tooth 0 + 50 deg), coil charged 3 ms before.
            if tooth == 3 && rev >= 3 {
                let spark = t + 50 * 10_000 / 360;
                acq.on_coil(&mut sink, spark - 3_000, true);
                acq.on_coil(&mut sink, spark, false);
                sparks.push(spark);
            }
        }
        t += 24 * tooth_us;
    }
    acq.poll(&mut sink, t, &view());
    let ign: Vec<_> = records(&sink)
        .into_iter()
        .filter_map(|r| match r.kind {
            RecordKind::Ignition(i) => Some((r.t_us, i)),
            _ => None,
        })
        .collect();
    assert_eq!(ign.len(), sparks.len());
    for ((t_us, i), spark) in ign.iter().zip(&sparks) {
        assert_eq!(t_us, spark);
        assert_eq!(i.dwell_us, 3_000);
        assert!(
            (f32::from(i.advance_ddeg) / 10.0 - 10.0).abs() < 0.5,
            "{i:?}"
        );
    }
}

fn sent_heartbeats(text: &str) -> usize {
    let mut sink = Blocks::default();
    let mut acq = recording_box(text, &mut sink);
    for t in (2_000..2_000_000).step_by(1_000) {
        acq.poll(&mut sink, t, &view());
    }
    acq.request_stop();
    acq.poll(&mut sink, 2_000_000, &view());
    records(&sink)
        .iter()
        .filter(|r| match r.kind {
            RecordKind::Can(c) => {
                assert_eq!(c.direction, Direction::Tx, "only the box's frames: {c:?}");
                c.id == u32::from(MbHeartbeat::ID)
            }
            _ => false,
        })
        .count()
}

#[test]
fn can_tx_logs_the_boxs_own_frames_as_sent() {
    // MB_Heartbeat every 100 ms over 2 s.
    let on = sent_heartbeats("can_tx = on\n");
    assert!((19..=21).contains(&on), "{on}");
    assert_eq!(sent_heartbeats("can_tx = off\n"), 0);
    assert!(!Config::default().can_tx);
}
