//! Synthetic rides in the box's own log format, for tests and benchmarks (beside the
//! simulator's sample logs).
//!
//! [`SynthRide`] is an endless, deterministic record stream of a plausible ride: CAN traffic of
//! every DBC message at its DBC cycle time (valid E2E checksums and counters), engine speed,
//! injection and ignition per engine cycle, IMU at 100 Hz (stamped a few ms before it is queued,
//! as the box's IMU interrupt does, so readers must reorder), battery voltage, RTC syncs and
//! events. [`write_session`] streams it into split files of a given size; nothing is held in
//! memory beyond one block.

use std::collections::BTreeMap;
use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use mb_log::header::{Calibration, FileHeader, FirmwareVersion, RtcAnchor};
use mb_log::record::{
    BatteryVoltage, CanFrame, Direction, EngineSpeed, Event, EventCode, IgnitionEvent, ImuSample,
    InjectionPulse, Record, RecordKind, RtcSync,
};
use mb_log::{encode_header, BlockWriter};
use scooter_bus::meta::{self, MessageSpec};

/// How the ride looks.
#[derive(Debug, Clone)]
pub struct SynthOptions {
    pub device_id: u64,
    pub session: u32,
    /// UTC at the start, µs since the epoch.
    pub start_unix_us: i64,
    /// Monotonic clock at the start (time since the box powered up).
    pub start_mono_us: u64,
    /// Stop after this much ride time.
    pub duration_s: f64,
    /// Start a new split file once a file reaches this size (0: one file).
    pub split_bytes: u64,
    /// RTC-sync record interval (0: none).
    pub rtc_sync_every_s: f64,
    /// The box's crystal error the RTC syncs correct, ppm (monotonic runs fast when > 0).
    pub mono_drift_ppm: f64,
    /// Config text stored in each header.
    pub config: String,
    pub calibration: Calibration,
}

impl Default for SynthOptions {
    fn default() -> Self {
        Self {
            device_id: 0x00C0_FFEE_0000_0001,
            session: 7,
            start_unix_us: 1_760_000_000_000_000,
            start_mono_us: 5_000_000,
            duration_s: 60.0,
            split_bytes: 0,
            rtc_sync_every_s: 10.0,
            mono_drift_ppm: 50.0,
            config: "# mb config\nrate_hz = 100\ncan_ids = all\n".to_string(),
            calibration: default_calibration(),
        }
    }
}

/// A plausible calibration block for the header (0 = unknown fields left 0).
pub fn default_calibration() -> Calibration {
    let points = [
        mb_log::header::DeadTimePoint {
            battery_mv: 6000,
            dead_time_us: 3370,
        },
        mb_log::header::DeadTimePoint {
            battery_mv: 8000,
            dead_time_us: 1970,
        },
        mb_log::header::DeadTimePoint {
            battery_mv: 10000,
            dead_time_us: 1380,
        },
        mb_log::header::DeadTimePoint {
            battery_mv: 14000,
            dead_time_us: 800,
        },
    ];
    Calibration {
        injector_flow_ug_per_s: 1_500_000,
        injector_ref_pressure_kpa: 300,
        fuel_pressure_kpa: 300,
        fuel_density_15c_g_per_m3: 745_000,
        dead_time: mb_log::header::DeadTimeTable::new(&points).unwrap_or_default(),
        wheel_circumference_um: 1_420_000,
        wheel_pulses_per_rev: 48,
        crank_teeth_per_rev: 24,
        crank_missing_teeth: 1,
        tdc_after_gap_ddeg: 600,
        can_bitrate: 500_000,
    }
}

/// A periodic source of records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Source {
    Can(usize),
    Engine,
    Imu,
    Battery,
    RtcSync,
    Events,
}

/// The ride as an endless record stream in queue order (time order up to the IMU's delay).
pub struct SynthRide {
    opts: SynthOptions,
    /// Ride time of each source's next emission, µs from the start.
    next: Vec<(u64, Source)>,
    counters: Vec<u8>,
    specs: Vec<&'static MessageSpec>,
    /// Engine cycle phase: injection and ignition every second revolution.
    revolution: u64,
    event_step: u32,
    /// IMU samples waiting to be queued (sample time, record).
    imu_queue: std::collections::VecDeque<(u64, Record)>,
    end_us: u64,
}

/// The IMU interrupt stamps a sample this long before the logger queues it.
const IMU_QUEUE_DELAY_US: u64 = 3_000;

impl SynthRide {
    pub fn new(opts: SynthOptions) -> Self {
        let specs: Vec<&'static MessageSpec> = meta::MESSAGES.to_vec();
        let mut next = Vec::new();
        for (i, spec) in specs.iter().enumerate() {
            let period = spec.cycle_time_ms.map_or(1000, u64::from) * 1000;
            // Stagger the messages so they do not all land on one microsecond.
            next.push((period / 2 + i as u64 * 137, Source::Can(i)));
        }
        next.push((1_000, Source::Engine));
        next.push((500, Source::Imu));
        next.push((0, Source::Battery));
        if opts.rtc_sync_every_s > 0.0 {
            next.push(((opts.rtc_sync_every_s * 1e6) as u64, Source::RtcSync));
        }
        next.push((0, Source::Events));
        let end_us = (opts.duration_s.max(0.0) * 1e6) as u64;
        Self {
            counters: vec![0; specs.len()],
            specs,
            next,
            revolution: 0,
            event_step: 0,
            imu_queue: Default::default(),
            end_us,
            opts,
        }
    }

    /// Ride profile: a 120 s cycle (accelerate, cruise at 45 km/h, brake, stand still).
    pub fn speed_kmh(t_s: f64) -> f64 {
        let p = t_s % 120.0;
        if p < 15.0 {
            45.0 * p / 15.0
        } else if p < 90.0 {
            45.0 + 0.5 * (p * 0.7).sin()
        } else if p < 105.0 {
            45.0 * (105.0 - p) / 15.0
        } else {
            0.0
        }
    }

    fn grip_percent(t_s: f64) -> f64 {
        let p = t_s % 120.0;
        if p < 15.0 {
            100.0
        } else if p < 90.0 {
            70.0 + 5.0 * (p * 0.3).sin()
        } else {
            0.0
        }
    }

    fn valve_percent(t_s: f64) -> f64 {
        let p = t_s % 120.0;
        if p < 15.0 {
            95.0
        } else if p < 90.0 {
            50.0 + 3.0 * (p * 0.5).sin()
        } else {
            2.0
        }
    }

    fn rpm(t_s: f64) -> f64 {
        1_800.0 + Self::speed_kmh(t_s) * 115.0
    }

    /// Velocity-control mode in the first half of every 10 minutes, original in the second.
    fn mode(t_s: f64) -> u32 {
        u32::from((t_s % 600.0) < 300.0)
    }

    fn mono(&self, ride_us: u64) -> u64 {
        // The box's crystal runs fast by `mono_drift_ppm`: more monotonic µs per true µs.
        let drift = ride_us as f64 * self.opts.mono_drift_ppm * 1e-6;
        self.opts.start_mono_us + ride_us + drift as u64
    }

    fn can_frame(&mut self, i: usize, t_s: f64) -> Option<CanFrame> {
        let spec = *self.specs.get(i)?;
        let mut data = [0u8; 8];
        let set = |data: &mut [u8; 8], name: &str, value: f64| {
            if let Some(sig) = spec.signal(name) {
                sig.insert_physical(data, value);
            }
        };
        let v = Self::speed_kmh(t_s);
        match spec.name {
            "MECU_Velocity" => {
                set(&mut data, "FrontValid", 1.0);
                set(&mut data, "RearValid", 1.0);
                set(
                    &mut data,
                    "SetVelocity",
                    (Self::grip_percent(t_s) * 0.45).min(45.0),
                );
                set(&mut data, "FrontVelocity", v);
                set(&mut data, "RearVelocity", v * 1.01);
            }
            "TPS_Position" => {
                let g = Self::grip_percent(t_s);
                set(&mut data, "GripPosition", g);
                set(&mut data, "ChannelA", g + 0.1);
                set(&mut data, "ChannelB", g - 0.1);
            }
            "TVA_Command" => set(&mut data, "Position", Self::valve_percent(t_s)),
            "TVA_Position" => set(&mut data, "Position", Self::valve_percent(t_s) - 0.3),
            "MECU_State" => {
                let mode = Self::mode(t_s);
                set(&mut data, "DrivingMode", f64::from(mode));
                set(&mut data, "TssSource", f64::from(mode));
                set(&mut data, "IgnitionRelay", 1.0);
                set(&mut data, "CruiseState", 1.0);
                set(&mut data, "TssFrequency", v * 2.0 * 13.0 * 4.0 / 1.42);
            }
            "HMI_RtcSet" => {
                let unix = self.opts.start_unix_us as f64 / 1e6 + t_s;
                set(&mut data, "UnixTime", unix.floor());
                set(&mut data, "Milliseconds", (unix.fract() * 1000.0).floor());
            }
            name if name.ends_with("_Heartbeat") => {
                set(&mut data, "NodeState", 1.0);
                set(&mut data, "Uptime", t_s.floor().min(65535.0));
                set(&mut data, "SoftwareMajor", 1.0);
            }
            _ => {}
        }
        if spec.e2e {
            let counter = self.counters.get_mut(i)?;
            scooter_bus::e2e::set_counter(&mut data, *counter);
            *counter = (*counter + 1) % 16;
            scooter_bus::e2e::fill_checksum(spec.id, &mut data);
        }
        let len = usize::from(spec.len).min(8);
        let direction = if spec.sender == meta::Node::Mb {
            Direction::Tx
        } else {
            Direction::Rx
        };
        CanFrame::new(u32::from(spec.id), false, data.get(..len)?, direction)
    }

    fn period_us(&self, source: Source, t_s: f64) -> u64 {
        match source {
            Source::Can(i) => self
                .specs
                .get(i)
                .and_then(|s| s.cycle_time_ms)
                .map_or(1_000_000, |ms| u64::from(ms) * 1000),
            Source::Engine => (60e6 / Self::rpm(t_s)) as u64,
            Source::Imu => 10_000,
            Source::Battery => 100_000,
            Source::RtcSync => (self.opts.rtc_sync_every_s * 1e6) as u64,
            Source::Events => 30_000_000,
        }
    }

    /// Records of one source emission at ride time `ride_us`.
    fn emit(&mut self, source: Source, ride_us: u64, out: &mut Vec<Record>) {
        let t_s = ride_us as f64 / 1e6;
        let t_us = self.mono(ride_us);
        match source {
            Source::Can(i) => {
                if let Some(frame) = self.can_frame(i, t_s) {
                    out.push(Record::new(t_us, RecordKind::Can(frame)));
                }
            }
            Source::Engine => {
                let rev = (60e6 / Self::rpm(t_s)) as u32;
                out.push(Record::new(
                    t_us,
                    RecordKind::EngineSpeed(EngineSpeed { rev_period_us: rev }),
                ));
                self.revolution += 1;
                if self.revolution % 2 == 0 {
                    let width = 1_400.0 + Self::valve_percent(t_s) * 30.0;
                    out.push(Record::new(
                        t_us + 50,
                        RecordKind::Injection(InjectionPulse {
                            width_us: width as u32,
                        }),
                    ));
                    let advance = if Self::mode(t_s) == 1 {
                        50
                    } else if Self::speed_kmh(t_s) > 40.0 {
                        -160
                    } else {
                        100
                    };
                    out.push(Record::new(
                        t_us + 100,
                        RecordKind::Ignition(IgnitionEvent {
                            advance_ddeg: advance,
                            dwell_us: 2_500,
                        }),
                    ));
                }
            }
            Source::Imu => {
                let phase = t_s * 0.2;
                let sample = ImuSample {
                    accel_cms2: [(phase.sin() * 80.0) as i16, 5, 981],
                    gyro_ddps: [(phase.cos() * 30.0) as i16, 2, -1],
                    roll_cdeg: ((t_s * 0.1).sin() * 800.0) as i16,
                    pitch_cdeg: ((t_s * 0.05).sin() * 150.0) as i16,
                    long_accel_cms2: (phase.sin() * 80.0) as i16,
                };
                self.imu_queue
                    .push_back((ride_us, Record::new(t_us, RecordKind::Imu(sample))));
            }
            Source::Battery => out.push(Record::new(
                t_us,
                RecordKind::Battery(BatteryVoltage {
                    millivolts: (13_200.0 + (t_s * 0.01).sin() * 400.0) as u16,
                }),
            )),
            Source::RtcSync => out.push(Record::new(
                t_us,
                RecordKind::RtcSync(RtcSync {
                    unix_us: self.opts.start_unix_us + ride_us as i64,
                    source: mb_log::record::rtc_source::BOX_RTC,
                }),
            )),
            Source::Events => {
                let (code, arg0, arg1) = match self.event_step {
                    0 => (EventCode::RecordingStart, 1, 0),
                    n if n % 10 == 5 => {
                        (EventCode::ModeChange, Self::mode(t_s), 1 - Self::mode(t_s))
                    }
                    n if n % 4 == 1 => (EventCode::Marker, n, 0),
                    n if n % 4 == 3 => (EventCode::CardStall, 180_000, 0),
                    _ => (EventCode::Cruise, 1, 4500),
                };
                self.event_step += 1;
                out.push(Record::new(
                    t_us,
                    RecordKind::Event(Event { code, arg0, arg1 }),
                ));
            }
        }
    }

    /// Records up to ride time `until_us`, appended to `out` in queue order. Returns false once
    /// the ride is over.
    fn step(&mut self, out: &mut Vec<Record>) -> bool {
        let Some((idx, &(t, source))) = self.next.iter().enumerate().min_by_key(|(_, (t, _))| *t)
        else {
            return false;
        };
        // Queue IMU samples whose delay has passed before anything later.
        while let Some(&(sample_us, _)) = self.imu_queue.front() {
            if sample_us + IMU_QUEUE_DELAY_US > t {
                break;
            }
            if let Some((_, r)) = self.imu_queue.pop_front() {
                out.push(r);
            }
        }
        if t > self.end_us {
            out.extend(self.imu_queue.drain(..).map(|(_, r)| r));
            return false;
        }
        self.emit(source, t, out);
        let period = self.period_us(source, t as f64 / 1e6).max(1);
        if let Some(slot) = self.next.get_mut(idx) {
            slot.0 = t + period;
        }
        true
    }

    /// Monotonic time at the end of the ride.
    pub fn end_mono_us(&self) -> u64 {
        self.mono(self.end_us)
    }
}

impl Iterator for SynthRide {
    type Item = Vec<Record>;

    /// One scheduler step's records (usually one).
    fn next(&mut self) -> Option<Vec<Record>> {
        let mut out = Vec::new();
        if self.step(&mut out) || !out.is_empty() {
            Some(out)
        } else {
            None
        }
    }
}

/// What [`write_session`] wrote.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Written {
    pub files: Vec<PathBuf>,
    pub bytes: u64,
    /// Records per type name (as in `mb_rides::Record::type_name`; `dropped` never occurs).
    pub counts: BTreeMap<&'static str, u64>,
    pub records: u64,
}

fn type_name(kind: &RecordKind) -> &'static str {
    mb_rides::Record::Box(*kind).type_name()
}

/// Writes a ride as split files `dir/S{session}_{split}.MBL` and returns what it wrote.
pub fn write_session(opts: &SynthOptions, dir: &Path) -> io::Result<Written> {
    fs::create_dir_all(dir)?;
    let mut ride = SynthRide::new(opts.clone());
    let mut written = Written::default();
    let mut split = 0u32;
    let mut pending: Vec<Record> = Vec::new();
    let mut ride_over = false;
    while !ride_over {
        let path = dir.join(format!("S{:04}_{:03}.MBL", opts.session, split));
        if pending.is_empty() {
            match ride.next() {
                Some(records) => pending = records,
                None if split > 0 => break,
                None => {}
            }
        }
        let first_mono = pending.first().map_or(opts.start_mono_us, |r| r.t_us);
        let drift = 1.0 + opts.mono_drift_ppm * 1e-6;
        let header = FileHeader {
            format_minor: mb_log::FORMAT_MINOR,
            device_id: opts.device_id,
            firmware: FirmwareVersion {
                major: 1,
                minor: 2,
                patch: 3,
                build: 0x00ab_cdef,
            },
            session: opts.session,
            split,
            start: RtcAnchor {
                unix_us: opts.start_unix_us
                    + ((first_mono - opts.start_mono_us) as f64 / drift) as i64,
                mono_us: first_mono,
                valid: true,
            },
            calibration: opts.calibration,
        };
        let blocks = encode_header(&header, opts.config.as_bytes())
            .map_err(|e| io::Error::other(e.to_string()))?;
        let mut writer: BlockWriter = blocks.data_writer();
        let mut out = BufWriter::with_capacity(256 * 1024, fs::File::create(&path)?);
        let mut size = 0u64;
        for block in blocks {
            out.write_all(&block)?;
            size += block.len() as u64;
        }
        loop {
            if pending.is_empty() {
                match ride.next() {
                    Some(records) => pending = records,
                    None => {
                        ride_over = true;
                        break;
                    }
                }
            }
            for record in pending.drain(..) {
                *written.counts.entry(type_name(&record.kind)).or_default() += 1;
                written.records += 1;
                if let Some(block) = writer
                    .push(&record)
                    .map_err(|e| io::Error::other(e.to_string()))?
                {
                    out.write_all(&block)?;
                    size += block.len() as u64;
                }
            }
            if opts.split_bytes > 0 && size >= opts.split_bytes {
                break;
            }
        }
        if let Some(block) = writer.flush() {
            out.write_all(&block)?;
            size += block.len() as u64;
        }
        out.flush()?;
        written.bytes += size;
        written.files.push(path);
        split += 1;
    }
    Ok(written)
}
