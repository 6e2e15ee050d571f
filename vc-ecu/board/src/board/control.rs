//! The 20 ms control task: one loop owns the `vc-ecu` logic, the CAN controller and every
//! actuator, so no state is shared between tasks. CAN frames are handed to the logic as they
//! arrive; every tick the input-capture queues are drained, the logic steps once and its outputs are
//! applied.

use embassy_futures::select::{select, Either};
use embassy_stm32::can::{Can, Frame};
use embassy_stm32::gpio::{Input as GpioInput, Output};
use embassy_stm32::peripherals::IWDG;
use embassy_stm32::wdg::IndependentWatchdog;
use embassy_time::{with_timeout, Duration, Instant, Ticker};
use embedded_can::Id;
use scooter_bus::{IgnitionRelay, TssSource};
use vc_ecu::params::CONTROL_PERIOD_US;
use vc_ecu::{Inputs, Mecu, MecuConfig, Outputs, SpeedInput};

use super::input_capture::{self, Input};
use super::log::{self, CanBusLog, FailSafeLog};
use super::persist;
use super::tss_out::TssPwm;

pub const CONTROL_PERIOD: Duration = Duration::from_micros(CONTROL_PERIOD_US);
/// Longest wait for a free CAN TX buffer per frame (four frames per period at most).
const TX_TIMEOUT: Duration = Duration::from_millis(1);

pub struct Io<'d> {
    pub can: Can<'d>,
    pub tss_pwm: TssPwm<'d>,
    /// High = emulated TSS (PWM) routed to the EC, low = original TSS.
    pub tss_select: Output<'d>,
    /// High = ignition relay closed (engine may run).
    pub ignition_relay: Output<'d>,
    /// Optional brake-light switch (high = braking; pulled down when not fitted).
    pub brake_switch: GpioInput<'d>,
    pub watchdog: IndependentWatchdog<'d, IWDG>,
}

fn speed_input(input: Input) -> SpeedInput {
    match input {
        Input::WheelA => SpeedInput::FrontA,
        Input::WheelB => SpeedInput::FrontB,
        Input::Tss => SpeedInput::RearTss,
    }
}

pub async fn run(mut io: Io<'_>) -> ! {
    let class4_latched = persist::class4_latched_at_boot();
    log::info!(
        "control loop starts, class 4 latched: {=bool}",
        class4_latched
    );
    let mut mecu = Mecu::new(MecuConfig {
        class4_latched,
        ..MecuConfig::default()
    });
    let mut fail_safe_log = FailSafeLog::new();
    let mut can_log = CanBusLog::new();
    let mut ticker = Ticker::every(CONTROL_PERIOD);
    io.watchdog.unleash();
    loop {
        match select(ticker.next(), io.can.read()).await {
            Either::First(()) => {
                let now_us = Instant::now().as_micros();
                for input in [Input::WheelA, Input::WheelB, Input::Tss] {
                    // Lost edges (queue overrun) need no report: the next width spans two
                    // pulses, which the logic's plausibility checks see.
                    for ticks in input_capture::drain(input).timestamps {
                        mecu.on_wheel_edge(now_us, speed_input(input), ticks);
                    }
                }
                let inputs = Inputs {
                    brake_switch: io.brake_switch.is_high(),
                };
                let outputs = mecu.step(now_us, &inputs);
                apply(&mut io, &outputs);
                fail_safe_log.update(outputs.status.class, outputs.status.active_errors);
                can_log.update(io.can.properties());
                if mecu.watchdog_may_be_fed(now_us) {
                    io.watchdog.pet();
                }
                for tx in &outputs.frames {
                    if let Ok(frame) = Frame::new_standard(tx.id, tx.payload()) {
                        // Never wait long for a TX buffer: with the bus unplugged (no ACK) the
                        // mailboxes stay full, and a blocked loop would starve the watchdog.
                        // A dropped frame is resent next period; receivers see the timeout.
                        let _ = with_timeout(TX_TIMEOUT, io.can.write(&frame)).await;
                    }
                }
            }
            Either::Second(Ok(envelope)) => {
                if let Id::Standard(id) = envelope.frame.id() {
                    let now_us = Instant::now().as_micros();
                    let _ = mecu.on_frame(now_us, id.as_raw(), envelope.frame.data());
                }
            }
            // Bus errors surface to the logic as missing frames (timeouts), nothing to do here.
            Either::Second(Err(_)) => {}
        }
    }
}

fn apply(io: &mut Io<'_>, outputs: &Outputs) {
    persist::store_class4_latched(outputs.class4_latched);
    io.ignition_relay
        .set_level((outputs.ignition_relay == IgnitionRelay::Closed).into());
    let emulated = outputs.tss_source == TssSource::Emulated;
    io.tss_select.set_level(emulated.into());
    io.tss_pwm.set_frequency(if emulated {
        outputs.tss_emulated_hz
    } else {
        0.0
    });
}
