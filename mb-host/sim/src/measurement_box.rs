//! The measurement box in the loop: `mb-firmware`'s [`Acquisition`] (the box's decoders,
//! attitude filter, CAN selection, bus protocol and recorder), unmodified, fed what its pins
//! and its CAN controller see, as the board's acquisition loop feeds it: bus frames as they
//! arrive, captured engine edges, IMU samples mapped to the vehicle's axes, battery ADC counts,
//! and a poll every millisecond. Its blocks go to a [`RecordSink`]; its own `MB_*` frames go on
//! the bus.

use mb_firmware::acquisition::{Acquisition, LoggerView};
use mb_firmware::imu::{AxisMap, ImuSample};
use mb_firmware::logger::{CardStatus, ConfigLoad};
use mb_firmware::queue::{BlockSink, QueuedBlock, QUEUE_BLOCKS};
use mb_firmware::time::UtcClock;
use mb_log::{CanFrame, Direction, FileHeader, FirmwareVersion};
use scooter_bus::Frame;

use crate::box_inputs::{capture_us, Pin, PinEdge, WHEEL};
use crate::recorder::RecordSink;

/// Device id of the simulated measurement box ("MBSIM" + 1).
pub const SIM_DEVICE_ID: u64 = 0x4D42_5349_4D00_0001;

/// Size of the simulated card, bytes (32 GiB).
pub const CARD_BYTES: u64 = 32 << 30;

/// The header's calibration fields from the host's calibration defaults (injector, fuel
/// density, wheel), in the header's integer units.
fn header_calibration(c: &mb_rides::calibration::Calibration) -> mb_log::Calibration {
    let inj = &c.injector;
    let points: Vec<mb_log::DeadTimePoint> = inj
        .dead_time_battery_v
        .iter()
        .zip(&inj.dead_time_ms)
        .take(mb_log::header::DEAD_TIME_POINTS)
        .map(|(v, t)| mb_log::DeadTimePoint {
            battery_mv: (v * 1000.0).round().clamp(0.0, f64::from(u16::MAX)) as u16,
            dead_time_us: (t * 1000.0).round().clamp(0.0, f64::from(u16::MAX)) as u16,
        })
        .collect();
    mb_log::Calibration {
        injector_flow_ug_per_s: (inj.static_flow_g_per_min * 1e6 / 60.0)
            .round()
            .clamp(0.0, f64::from(u32::MAX)) as u32,
        injector_ref_pressure_kpa: inj.reference_delta_p_kpa.round().clamp(0.0, 65535.0) as u16,
        fuel_pressure_kpa: inj.delta_p_kpa.round().clamp(0.0, 65535.0) as u16,
        fuel_density_15c_g_per_m3: (c.fuel.density_15c_kg_per_l * 1e6)
            .round()
            .clamp(0.0, f64::from(u32::MAX)) as u32,
        dead_time: mb_log::DeadTimeTable::new(&points).unwrap_or_default(),
        wheel_circumference_um: (c.vehicle.wheel_circumference_m * 1e6)
            .round()
            .clamp(0.0, f64::from(u32::MAX)) as u32,
        ..Default::default()
    }
}

/// The log-file header template of the simulated box: calibration from the host's defaults
/// (`mb_rides::calibration`), so the report measures what the simulator injected.
pub fn header_template() -> FileHeader {
    let mut calibration = header_calibration(&mb_rides::calibration::Calibration::default());
    calibration.wheel_pulses_per_rev = vc_ecu::params::ENCODER_STEPS as u16;
    calibration.can_bitrate = scooter_bus::BITRATE;
    FileHeader {
        format_minor: mb_log::FORMAT_MINOR,
        device_id: SIM_DEVICE_ID,
        firmware: FirmwareVersion {
            major: 0,
            minor: 1,
            patch: 0,
            build: 0,
        },
        session: 0,
        split: 0,
        start: mb_log::RtcAnchor::default(),
        calibration,
    }
}

/// The box's queue as the firmware sees it: every block goes straight to the sink.
struct Card<'a> {
    sink: &'a mut dyn RecordSink,
    blocks: &'a mut u64,
}

impl BlockSink for Card<'_> {
    fn try_push(&mut self, block: QueuedBlock) -> Result<(), QueuedBlock> {
        self.sink.block(&block);
        *self.blocks += 1;
        Ok(())
    }

    fn free_slots(&self) -> usize {
        QUEUE_BLOCKS
    }

    fn capacity_slots(&self) -> usize {
        QUEUE_BLOCKS
    }
}

/// How the simulated box is set up.
#[derive(Clone, Debug)]
pub struct BoxSetup<'a> {
    /// The card's `MBCONFIG.TXT`.
    pub config_text: &'a str,
    /// Session number the card's next recording gets.
    pub session: u32,
    /// UTC the box's RTC reads at monotonic 0, s since the Unix epoch.
    pub rtc_epoch_s: u64,
    /// How the board maps the IMU chip's axes to the vehicle's.
    pub imu_axes: AxisMap,
}

/// The measurement box node.
pub struct MeasurementBox {
    acq: Acquisition,
    imu_axes: AxisMap,
    session: u32,
    blocks: u64,
}

impl MeasurementBox {
    /// A box powered up at monotonic 0 with its card in and its config read. A config the
    /// firmware rejects is what the board would do with it: defaults, and a config-error event.
    pub fn new(setup: &BoxSetup<'_>) -> Self {
        let clock = UtcClock::from_rtc(i64::try_from(setup.rtc_epoch_s).unwrap_or(0), 0, 0);
        let mut acq = Acquisition::new(header_template(), WHEEL, clock);
        let bytes = setup.config_text.as_bytes();
        let mut load = ConfigLoad {
            result: mb_firmware::config::parse(bytes).map(Some),
            text: Default::default(),
        };
        // The board reads at most the config's size limit; a longer file fails to parse.
        let _ = load
            .text
            .extend_from_slice(&bytes[..bytes.len().min(load.text.capacity())]);
        acq.apply_config(load);
        Self {
            acq,
            imu_axes: setup.imu_axes,
            session: setup.session,
            blocks: 0,
        }
    }

    fn view(&self) -> LoggerView {
        LoggerView {
            card: CardStatus::Ready,
            next_session: Some(self.session),
            free_bytes: CARD_BYTES.saturating_sub(self.blocks * mb_log::BLOCK_SIZE as u64),
            stalled_for_us: 0,
            longest_write_us: 0,
        }
    }

    /// Whether a recording is open.
    pub fn is_recording(&self) -> bool {
        self.acq.recorder().is_recording()
    }

    /// Records the recorder took, since power-up.
    pub fn records(&self) -> u64 {
        self.acq.recorder().records_accepted()
    }

    /// Records the recorder dropped (0 with a card that never stalls; kept as a check).
    pub fn dropped(&self) -> u64 {
        self.acq.recorder().dropped_total()
    }

    /// A frame the box's CAN controller received at `t_us`.
    pub fn on_frame(&mut self, sink: &mut dyn RecordSink, t_us: u64, frame: &Frame) {
        if let Some(can) = CanFrame::new(u32::from(frame.id), false, frame.payload(), Direction::Rx)
        {
            let mut blocks = 0;
            let mut card = Card {
                sink,
                blocks: &mut blocks,
            };
            self.acq.on_can(&mut card, t_us, &can);
            self.blocks += blocks;
        }
    }

    /// Engine edges (in time order), stamped by the box's 1 MHz input capture.
    pub fn on_edges(&mut self, sink: &mut dyn RecordSink, edges: &[PinEdge]) {
        let mut blocks = 0;
        let mut card = Card {
            sink,
            blocks: &mut blocks,
        };
        for e in edges {
            let t = capture_us(e.t_us);
            match e.pin {
                Pin::Tooth => self.acq.on_tooth(&mut card, t),
                Pin::Injector(open) => self.acq.on_injector(&mut card, t, open),
                Pin::Coil(energised) => self.acq.on_coil(&mut card, t, energised),
            }
        }
        self.blocks += blocks;
    }

    /// One IMU sample in the chip's axes; the board maps it to the vehicle's.
    pub fn on_imu(&mut self, sink: &mut dyn RecordSink, t_us: u64, chip: &ImuSample) {
        let sample = ImuSample {
            accel: self.imu_axes.apply(chip.accel),
            gyro: self.imu_axes.apply(chip.gyro),
        };
        let mut blocks = 0;
        let mut card = Card {
            sink,
            blocks: &mut blocks,
        };
        self.acq.on_imu(&mut card, t_us, &sample);
        self.blocks += blocks;
    }

    /// A battery ADC reading.
    pub fn on_battery(&mut self, sink: &mut dyn RecordSink, t_us: u64, counts: u16) {
        let mut blocks = 0;
        let mut card = Card {
            sink,
            blocks: &mut blocks,
        };
        self.acq.on_battery(&mut card, t_us, counts);
        self.blocks += blocks;
    }

    /// The millisecond poll: recording start/stop, RTC sync, splits; the box's frames due now
    /// are appended to `tx`.
    pub fn poll(&mut self, sink: &mut dyn RecordSink, t_us: u64, tx: &mut Vec<Frame>) {
        let view = self.view();
        let mut blocks = 0;
        let mut card = Card {
            sink,
            blocks: &mut blocks,
        };
        let out = self.acq.poll(&mut card, t_us, &view);
        self.blocks += blocks;
        tx.extend(out.tx.iter().copied());
    }

    /// The ride ends at `t_us`: the recording is stopped (as the HMI's stop button does) and
    /// its last blocks queued.
    pub fn finish(&mut self, sink: &mut dyn RecordSink, t_us: u64) {
        if self.is_recording() {
            self.acq.request_stop();
            let mut tx = Vec::new();
            self.poll(sink, t_us, &mut tx);
        }
    }
}
