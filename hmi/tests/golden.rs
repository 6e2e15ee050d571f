//! Golden images: each screen state, reached by feeding encoded bus frames to the HMI, is
//! rendered and compared pixel by pixel with `tests/golden/<state>.png`.
//!
//! Re-bless after an intended change of the drawing (then look at the images):
//!
//! ```text
//! HMI_BLESS=1 cargo test -p hmi --features png --test golden
//! ```
//!
//! On a mismatch the rendered image is written next to the golden one as `<state>.actual.png`
//! (ignored by git) and the test names the differing pixels.

mod common;

use std::path::{Path, PathBuf};

use common::{Bus, Traffic};
use eco_score::{Reference, BANDS};
use hmi::{Direction, Hmi};
use scooter_bus::enums::{
    ActiveErrors, CardState, CruiseState, DrivingMode, ErrorId, FailSafeClass, IgnitionRelay,
    RecordingState, TssSource,
};
use scooter_bus::messages::{MbEngine, MbStatus, MecuState, MecuVelocity};

/// A fixed reference for the images (the firmware's own table follows the sample logs):
/// 0.30 ml/s in every band.
fn reference() -> Reference {
    Reference {
        rate_ul_per_s: [Some(300.0); BANDS],
    }
}

fn riding(mode: DrivingMode, kmh: f32, set_kmh: f32) -> Traffic {
    Traffic {
        state: Some(MecuState {
            driving_mode: mode,
            tss_source: if mode == DrivingMode::VelocityControl {
                TssSource::Emulated
            } else {
                TssSource::Original
            },
            ignition_relay: IgnitionRelay::Closed,
            ..Default::default()
        }),
        velocity: Some(MecuVelocity {
            front_valid: true,
            rear_valid: true,
            set_velocity_kmh: set_kmh,
            front_velocity_kmh: kmh,
            rear_velocity_kmh: kmh,
            ..Default::default()
        }),
        engine: Some(MbEngine {
            engine_speed_rpm: 6800,
            injection_time_ms: 3.65,
            fuel_rate_l_per_h: 0.81,
            ignition_advance_deg: 5.0,
        }),
        status: Some(MbStatus {
            recording_state: RecordingState::Recording,
            card_state: CardState::Ready,
            session: 12,
            split: 1,
            free_space_mib: 3000,
        }),
        mecu_alive: true,
        mb_alive: true,
    }
}

fn with_state(mut t: Traffic, f: impl FnOnce(&mut MecuState)) -> Traffic {
    if let Some(s) = t.state.as_mut() {
        f(s);
    }
    t
}

/// Each named state and how it is reached.
fn states() -> Vec<(&'static str, Hmi, u64)> {
    let mut out = Vec::new();

    // VC at the limit with cruise active at 40 km/h, 2 minutes of riding below the reference's
    // fuel rate: a partly built leaf and a positive score.
    let (mut hmi, mut bus) = (Hmi::new(reference()), Bus::default());
    let t = with_state(riding(DrivingMode::VelocityControl, 40.3, 40.0), |s| {
        s.cruise_state = CruiseState::Active;
        s.cruise_set_speed_kmh = 40.0;
    });
    bus.run(&mut hmi, &t, 120_000_000);
    out.push(("vc-cruise-active", hmi, bus.now_us));

    // Original mode at standstill, idling, not recording; the rider asked for VC while rolling.
    let (mut hmi, mut bus) = (Hmi::new(reference()), Bus::default());
    let mut t = riding(DrivingMode::Original, 12.0, 12.0);
    t.engine = Some(MbEngine {
        engine_speed_rpm: 1850,
        injection_time_ms: 1.21,
        fuel_rate_l_per_h: 0.12,
        ignition_advance_deg: 10.0,
    });
    t.status = t.status.map(|s| MbStatus {
        recording_state: RecordingState::Idle,
        ..s
    });
    bus.run(&mut hmi, &t, 5_000_000);
    hmi.on_joystick(bus.now_us, Direction::Right);
    bus.run(&mut hmi, &t, 500_000);
    out.push(("original-refused-mode-change", hmi, bus.now_us));

    // Fail-safe rows 1-2: both calibrations required (class 1), cruise suspended at 35 km/h.
    let (mut hmi, mut bus) = (Hmi::new(reference()), Bus::default());
    let t = with_state(riding(DrivingMode::VelocityControl, 31.0, 31.0), |s| {
        s.fail_safe_class = FailSafeClass::Warning;
        s.active_errors = ActiveErrors::empty()
            .with(ErrorId::TpsCalibrationRequired)
            .with(ErrorId::TvaCalibrationRequired);
        s.cruise_state = CruiseState::Suspended;
        s.cruise_set_speed_kmh = 35.0;
    });
    bus.run(&mut hmi, &t, 10_000_000);
    out.push(("failsafe-calibration-required", hmi, bus.now_us));

    // Class 4: the TVA failed, the engine is shut down, cruise inhibited; the card is full.
    let (mut hmi, mut bus) = (Hmi::new(reference()), Bus::default());
    let mut t = with_state(riding(DrivingMode::VelocityControl, 0.0, 0.0), |s| {
        s.fail_safe_class = FailSafeClass::EngineShutdown;
        s.active_errors = ActiveErrors::empty().with(ErrorId::TvaError);
        s.ignition_relay = IgnitionRelay::Open;
        s.cruise_state = CruiseState::Inhibited;
    });
    t.engine = Some(MbEngine::default());
    t.status = t.status.map(|s| MbStatus {
        recording_state: RecordingState::Idle,
        card_state: CardState::Full,
        ..s
    });
    bus.run(&mut hmi, &t, 3_000_000);
    out.push(("failsafe-engine-shutdown", hmi, bus.now_us));

    // The MECU and the MB went silent: every MECU and MB element says so.
    let (mut hmi, mut bus) = (Hmi::new(reference()), Bus::default());
    bus.run(
        &mut hmi,
        &riding(DrivingMode::VelocityControl, 30.0, 30.0),
        3_000_000,
    );
    bus.run(&mut hmi, &Traffic::default(), 2_000_000);
    out.push(("bus-silent", hmi, bus.now_us));
    out
}

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn decode_rgb(bytes: &[u8]) -> Result<(u32, u32, Vec<u8>), String> {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().map_err(|e| e.to_string())?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
    if info.color_type != png::ColorType::Rgb || info.bit_depth != png::BitDepth::Eight {
        return Err(format!(
            "{:?} {:?}, expected 8-bit RGB",
            info.color_type, info.bit_depth
        ));
    }
    buf.truncate(info.buffer_size());
    Ok((info.width, info.height, buf))
}

#[test]
fn every_screen_state_matches_its_golden_image() {
    let bless = std::env::var_os("HMI_BLESS").is_some();
    let mut failures = Vec::new();
    let states = states();
    let mut names: Vec<&str> = states.iter().map(|(n, _, _)| *n).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), states.len(), "state names are unique");
    for (name, hmi, now_us) in &states {
        let png = hmi::png::render_png(&hmi.screen(*now_us));
        let path = golden_dir().join(format!("{name}.png"));
        if bless {
            std::fs::write(&path, &png).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            continue;
        }
        let (_, _, actual) = decode_rgb(&png).expect("our own PNG decodes");
        let verdict = match std::fs::read(&path) {
            Err(e) => Some(format!("{}: {e} (bless with HMI_BLESS=1)", path.display())),
            Ok(bytes) => match decode_rgb(&bytes) {
                Err(e) => Some(format!("{}: {e}", path.display())),
                Ok((w, h, _)) if (w, h) != (hmi::WIDTH, hmi::HEIGHT) => {
                    Some(format!("{}: {w}x{h}, expected 480x272", path.display()))
                }
                Ok((_, _, golden)) => {
                    let differing: Vec<usize> = (0..golden.len() / 3)
                        .filter(|i| golden[i * 3..i * 3 + 3] != actual[i * 3..i * 3 + 3])
                        .collect();
                    (!differing.is_empty()).then(|| {
                        let first = differing[0];
                        format!(
                            "{name}: {} pixels differ, first at x={} y={}",
                            differing.len(),
                            first % hmi::WIDTH as usize,
                            first / hmi::WIDTH as usize
                        )
                    })
                }
            },
        };
        if let Some(v) = verdict {
            let actual_path = golden_dir().join(format!("{name}.actual.png"));
            let _ = std::fs::write(&actual_path, &png);
            failures.push(format!("{v}; rendered: {}", actual_path.display()));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn states_differ_where_the_bus_differs() {
    // The images are worth comparing only if the states behind them are what the names say.
    let states = states();
    let screen = |name: &str| {
        let (_, hmi, t) = states.iter().find(|(n, _, _)| *n == name).unwrap();
        hmi.screen(*t)
    };
    let cruise = screen("vc-cruise-active");
    assert_eq!(cruise.mecu.unwrap().cruise, CruiseState::Active);
    let score = cruise.eco.score_percent.unwrap();
    // 0.81 l/h = 225 ul/s against 300 ul/s: 25 % saved.
    assert!((score - 25.0).abs() < 0.5, "{score}");
    assert!(
        cruise.eco.leaf > 0.0 && cruise.eco.leaf < 1.0,
        "{}",
        cruise.eco.leaf
    );
    let refused = screen("original-refused-mode-change");
    assert_eq!(refused.note, Some(hmi::screen::HmiNote::StopToChangeMode));
    let silent = screen("bus-silent");
    assert!(silent.mecu.is_none() && silent.velocity.is_none() && silent.engine.is_none());
    assert!(silent.mecu_silent && silent.mb_silent);
    let cal = screen("failsafe-calibration-required");
    let errors = cal.mecu.unwrap().errors;
    assert!(errors.contains(ErrorId::TpsCalibrationRequired));
    assert!(errors.contains(ErrorId::TvaCalibrationRequired));
}
