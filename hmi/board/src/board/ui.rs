//! The HMI loop: one task owns the `hmi` logic, the CAN controller, the joystick and the frame
//! buffer. Frames are handed to the logic as they arrive; every 10 ms the joystick is sampled
//! and the frames the logic has due are sent; every 100 ms the screen is redrawn.

use embassy_futures::select::{select, Either};
use embassy_stm32::can::{Can, Frame};
use embassy_stm32::gpio::Input;
use embassy_time::{with_timeout, Duration, Instant, Ticker};
use embedded_can::Id;
use hmi::{Framebuffer, Hmi, Joystick, JoystickLevels, JoystickOutcome};
use scooter_bus::enums::{CruiseRequest, DrivingModeRequest, RecordingRequest};

use super::display::Display;
use super::log;

/// Joystick sampling and transmit period.
const TICK: Duration = Duration::from_millis(10);
/// Ticks per screen redraw (10 Hz).
const REDRAW_TICKS: u32 = 10;
/// Longest wait for a free CAN TX buffer per frame.
const TX_TIMEOUT: Duration = Duration::from_millis(1);

pub struct JoystickPins<'d> {
    pub up: Input<'d>,
    pub down: Input<'d>,
    pub left: Input<'d>,
    pub right: Input<'d>,
    pub press: Input<'d>,
}

impl JoystickPins<'_> {
    /// Contacts close to ground (pull-ups): low = pushed.
    fn levels(&self) -> JoystickLevels {
        JoystickLevels {
            up: self.up.is_low(),
            down: self.down.is_low(),
            left: self.left.is_low(),
            right: self.right.is_low(),
            press: self.press.is_low(),
        }
    }
}

pub struct Io<'d> {
    pub can: Can<'d>,
    pub display: Display<'d>,
    pub joystick: JoystickPins<'d>,
    pub brake: Input<'d>,
}

pub async fn run(mut io: Io<'_>) -> ! {
    let mut hmi = Hmi::new(hmi::eco::ORIGINAL_MODE_REFERENCE);
    let mut joystick = Joystick::new();
    let mut ticker = Ticker::every(TICK);
    let mut ticks: u32 = 0;
    loop {
        match select(ticker.next(), io.can.read()).await {
            Either::First(()) => {
                let now_us = Instant::now().as_micros();
                hmi.set_brake(io.brake.is_high());
                if let Some(direction) = joystick.sample(io.joystick.levels()) {
                    let outcome = hmi.on_joystick(now_us, direction);
                    log::info!("joystick: {=str}", outcome_name(outcome));
                }
                let mut due: [Option<scooter_bus::Frame>; 4] = [None; 4];
                let mut n = 0;
                hmi.poll(now_us, |f| {
                    if n < due.len() {
                        due[n] = Some(f);
                        n += 1;
                    }
                });
                for tx in due.iter().flatten() {
                    if let Ok(frame) = Frame::new_standard(tx.id, tx.payload()) {
                        // A dropped frame is resent next cycle; receivers see the timeout.
                        let _ = with_timeout(TX_TIMEOUT, io.can.write(&frame)).await;
                    }
                }
                ticks = ticks.wrapping_add(1);
                if ticks % REDRAW_TICKS == 0 {
                    let screen = hmi.screen(now_us);
                    if let Ok(mut fb) = Framebuffer::new(&mut io.display.frame[..]) {
                        let Ok(()) = hmi::render::draw(&screen, &mut fb);
                    }
                }
            }
            Either::Second(Ok(envelope)) => {
                if let Id::Standard(id) = envelope.frame.id() {
                    let now_us = Instant::now().as_micros();
                    hmi.on_frame(now_us, id.as_raw(), envelope.frame.data());
                }
            }
            // Bus errors surface to the logic as missing frames (timeouts).
            Either::Second(Err(_)) => {}
        }
    }
}

/// What a push did, for the log.
fn outcome_name(outcome: JoystickOutcome) -> &'static str {
    match outcome {
        JoystickOutcome::Cruise(CruiseRequest::Set) => "cruise set",
        JoystickOutcome::Cruise(CruiseRequest::Resume) => "cruise resume",
        JoystickOutcome::Cruise(_) => "cruise cancel",
        JoystickOutcome::Mode(DrivingModeRequest::Original) => "mode original",
        JoystickOutcome::Mode(_) => "mode VC",
        JoystickOutcome::Recording(RecordingRequest::Start) => "recording start",
        JoystickOutcome::Recording(_) => "recording stop",
        JoystickOutcome::Refused(_) => "mode change refused while moving",
    }
}
