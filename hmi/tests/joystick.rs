//! The joystick walked through every command, from the contacts' levels (debounced at the
//! board's 10 ms sampling) to the `HMI_Command` frames on the bus, read back with the codec
//! and the bus's edge rule: a receiver acts on the change from None to a request in a frame
//! that passed its E2E check.

mod common;

use common::{Bus, Traffic};
use eco_score::{Reference, BANDS};
use hmi::{Direction, Hmi, Joystick, JoystickLevels, JoystickOutcome};
use scooter_bus::e2e::{AliveCounterMonitor, E2eStatus};
use scooter_bus::enums::{
    CruiseRequest, CruiseState, DrivingMode, DrivingModeRequest, RecordingRequest, RecordingState,
};
use scooter_bus::messages::{
    HmiCommand, HmiHeartbeat, HmiRtcSet, MbStatus, MecuState, MecuVelocity, HMI_COMMAND,
};
use scooter_bus::Frame;

fn reference() -> Reference {
    Reference {
        rate_ul_per_s: [Some(300.0); BANDS],
    }
}

fn levels(d: Option<Direction>) -> JoystickLevels {
    JoystickLevels {
        up: d == Some(Direction::Up),
        down: d == Some(Direction::Down),
        left: d == Some(Direction::Left),
        right: d == Some(Direction::Right),
        press: d == Some(Direction::Press),
    }
}

/// The HMI_Command frames of `sent`, decoded, each checked by an E2E monitor.
fn commands(sent: &[(u64, Frame)], monitor: &mut AliveCounterMonitor) -> Vec<HmiCommand> {
    sent.iter()
        .filter(|(_, f)| f.id == HmiCommand::ID)
        .map(|(t, f)| {
            let status = monitor.check((t / 1000) as u32, f.payload());
            assert!(
                matches!(status, E2eStatus::Ok | E2eStatus::Initial),
                "{status:?} at {t} us"
            );
            HmiCommand::decode(f.payload()).expect("the HMI's frames decode")
        })
        .collect()
}

/// Edges a receiver acts on, with how many frames each request was held.
fn edges<T: Copy + PartialEq>(values: &[T], none: T) -> Vec<(T, usize)> {
    let mut out: Vec<(T, usize)> = Vec::new();
    let mut last = none;
    for v in values {
        if *v != none && last == none {
            out.push((*v, 0));
        }
        if *v != none {
            out.last_mut().expect("an edge started").1 += 1;
        }
        last = *v;
    }
    out
}

struct Rider {
    hmi: Hmi,
    joystick: Joystick,
    bus: Bus,
    traffic: Traffic,
    sent: Vec<(u64, Frame)>,
    outcomes: Vec<JoystickOutcome>,
}

impl Rider {
    fn new(traffic: Traffic) -> Self {
        let mut r = Rider {
            hmi: Hmi::new(reference()),
            joystick: Joystick::new(),
            bus: Bus::default(),
            traffic,
            sent: Vec::new(),
            outcomes: Vec::new(),
        };
        r.wait(1_000_000);
        r
    }

    fn wait(&mut self, us: u64) {
        let sent = self.bus.run(&mut self.hmi, &self.traffic, us);
        self.sent.extend(sent);
    }

    /// Holds the joystick in `direction` for 100 ms (10 samples), then releases it.
    fn push(&mut self, direction: Direction) {
        for held in [true; 10].into_iter().chain([false; 10]) {
            let now = self.bus.now_us;
            let d = held.then_some(direction);
            if let Some(d) = self.joystick.sample(levels(d)) {
                self.outcomes.push(self.hmi.on_joystick(now, d));
            }
            self.wait(10_000);
        }
        self.wait(500_000);
    }
}

fn standing(mode: DrivingMode) -> Traffic {
    Traffic {
        state: Some(MecuState {
            driving_mode: mode,
            cruise_state: CruiseState::Ready,
            ..Default::default()
        }),
        velocity: Some(MecuVelocity {
            front_valid: true,
            rear_valid: true,
            ..Default::default()
        }),
        status: Some(MbStatus::default()),
        mecu_alive: true,
        mb_alive: true,
        ..Default::default()
    }
}

#[test]
fn joystick_walks_through_every_command() {
    let mut r = Rider::new(standing(DrivingMode::Original));

    // Mode at standstill: right = VC, left = original (a level on the bus).
    r.push(Direction::Right);
    assert_eq!(r.hmi.mode_request(), DrivingModeRequest::VelocityControl);
    r.traffic.state.as_mut().unwrap().driving_mode = DrivingMode::VelocityControl;

    // Riding at 38 km/h: up sets cruise; a mode change is refused while moving.
    r.traffic.velocity.as_mut().unwrap().front_velocity_kmh = 38.0;
    r.wait(300_000);
    r.push(Direction::Up);
    r.push(Direction::Left);
    assert_eq!(r.hmi.mode_request(), DrivingModeRequest::VelocityControl);
    assert_eq!(
        r.hmi.screen(r.bus.now_us).note,
        Some(hmi::screen::HmiNote::StopToChangeMode)
    );
    // Down cancels; with the set speed stored (Suspended) up resumes.
    r.traffic.state.as_mut().unwrap().cruise_state = CruiseState::Active;
    r.push(Direction::Down);
    r.traffic.state.as_mut().unwrap().cruise_state = CruiseState::Suspended;
    r.push(Direction::Up);
    // Press starts a recording; pressed while recording, it stops it.
    r.push(Direction::Press);
    r.traffic.status.as_mut().unwrap().recording_state = RecordingState::Recording;
    r.wait(300_000);
    r.push(Direction::Press);
    // Back at standstill: left = original.
    r.traffic.velocity.as_mut().unwrap().front_velocity_kmh = 0.0;
    r.wait(300_000);
    r.push(Direction::Left);

    assert_eq!(
        r.outcomes,
        vec![
            JoystickOutcome::Mode(DrivingModeRequest::VelocityControl),
            JoystickOutcome::Cruise(CruiseRequest::Set),
            JoystickOutcome::Refused(hmi::screen::HmiNote::StopToChangeMode),
            JoystickOutcome::Cruise(CruiseRequest::Cancel),
            JoystickOutcome::Cruise(CruiseRequest::Resume),
            JoystickOutcome::Recording(RecordingRequest::Start),
            JoystickOutcome::Recording(RecordingRequest::Stop),
            JoystickOutcome::Mode(DrivingModeRequest::Original),
        ]
    );

    let mut monitor = AliveCounterMonitor::for_message(&HMI_COMMAND);
    let frames = commands(&r.sent, &mut monitor);
    let cruise: Vec<_> = frames.iter().map(|c| c.cruise_request).collect();
    let recording: Vec<_> = frames.iter().map(|c| c.recording_request).collect();
    assert_eq!(
        edges(&cruise, CruiseRequest::None),
        vec![
            (CruiseRequest::Set, 3),
            (CruiseRequest::Cancel, 3),
            (CruiseRequest::Resume, 3)
        ]
    );
    assert_eq!(
        edges(&recording, RecordingRequest::None),
        vec![(RecordingRequest::Start, 3), (RecordingRequest::Stop, 3)]
    );
    // The mode level: None until the first choice, then VC, then original at the end.
    let modes: Vec<_> = frames.iter().map(|c| c.driving_mode_request).collect();
    let mut changes = modes.clone();
    changes.dedup();
    assert_eq!(
        changes,
        vec![
            DrivingModeRequest::None,
            DrivingModeRequest::VelocityControl,
            DrivingModeRequest::Original
        ]
    );
    // Every 50 ms (DBC cycle time), E2E accepted throughout.
    for pair in r
        .sent
        .iter()
        .filter(|(_, f)| f.id == HmiCommand::ID)
        .collect::<Vec<_>>()
        .windows(2)
    {
        assert_eq!(pair[1].0 - pair[0].0, 50_000);
    }
    assert!(r.sent.iter().any(|(_, f)| f.id == HmiHeartbeat::ID));
}

#[test]
fn pushes_in_quick_succession_stay_separate_edges() {
    // Two presses closer than one request's hold: the second waits for the first to end, and
    // a None frame separates them, so a receiver sees two edges.
    let mut r = Rider::new(standing(DrivingMode::VelocityControl));
    let now = r.bus.now_us;
    r.hmi.on_joystick(now, Direction::Up);
    r.hmi.on_joystick(now, Direction::Down);
    r.wait(1_000_000);
    let mut monitor = AliveCounterMonitor::for_message(&HMI_COMMAND);
    let cruise: Vec<_> = commands(&r.sent, &mut monitor)
        .iter()
        .map(|c| c.cruise_request)
        .collect();
    assert_eq!(
        edges(&cruise, CruiseRequest::None),
        vec![(CruiseRequest::Set, 3), (CruiseRequest::Cancel, 3)]
    );
}

#[test]
fn one_lost_frame_neither_drops_nor_repeats_a_request() {
    let mut r = Rider::new(standing(DrivingMode::VelocityControl));
    r.push(Direction::Press);
    let mut monitor = AliveCounterMonitor::for_message(&HMI_COMMAND);
    let frames = commands(&r.sent, &mut monitor);
    let first = frames
        .iter()
        .position(|c| c.recording_request == RecordingRequest::Start)
        .unwrap();
    for lost in first..first + 3 {
        let seen: Vec<_> = frames
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != lost)
            .map(|(_, c)| c.recording_request)
            .collect();
        assert_eq!(
            edges(&seen, RecordingRequest::None).len(),
            1,
            "frame {lost} lost"
        );
    }
}

#[test]
fn rtc_set_once_at_start_up_three_times_when_the_rider_sets_it() {
    let mut r = Rider::new(standing(DrivingMode::VelocityControl));
    let t0 = r.bus.now_us;
    r.hmi.set_clock(t0, 1_711_972_800_250, false);
    r.wait(1_000_000);
    let t1 = r.bus.now_us;
    r.hmi.set_clock(t1, 1_711_980_000_000, true);
    r.wait(1_000_000);
    let rtc: Vec<(u64, HmiRtcSet)> = r
        .sent
        .iter()
        .filter(|(_, f)| f.id == HmiRtcSet::ID)
        .map(|(t, f)| (*t, HmiRtcSet::decode(f.payload()).unwrap()))
        .collect();
    assert_eq!(rtc.len(), 4, "{rtc:?}");
    assert_eq!(
        (rtc[0].1.unix_time_s, rtc[0].1.milliseconds),
        (1_711_972_800, 250)
    );
    assert_eq!(rtc[1].0, t1);
    for (i, (t, m)) in rtc[1..].iter().enumerate() {
        assert_eq!(*t, t1 + 100_000 * i as u64);
        // The clock runs on between the repeats.
        assert_eq!(
            u64::from(m.unix_time_s) * 1000 + u64::from(m.milliseconds),
            1_711_980_000_000 + 100 * i as u64
        );
    }
}
