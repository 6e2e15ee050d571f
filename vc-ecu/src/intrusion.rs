//! Frames the MECU must never receive: its own ids.
//!
//! A CAN controller does not receive the frames it sends itself, so a TVA_Command, MECU_State,
//! MECU_Velocity or MECU_Heartbeat on the MECU's receive side was sent by another node: a rogue
//! or replaying node impersonates the MECU. The checksum and alive counter cannot tell (a CRC is
//! no MAC; anyone on the bus can compute it), but the id alone can.
//!
//! | frame seen | fail-safe ID | class, action | detected after |
//! |---|---|---|---|
//! | TVA_Command | 6 (TVA error) | 4: ignition relay opens | the first frame + one control step (20 ms) |
//! | MECU_State, MECU_Velocity, MECU_Heartbeat | 3 (HMI CAN error) | 2: cruise control disabled | the first frame + one control step |
//!
//! A foreign TVA_Command moves the throttle valve past the velocity controller, so only the
//! ignition relay is a safe answer (class 4 latches until power cycle). Foreign MECU status
//! frames reach only the HMI and the measurement box: what the rider sees can no longer be
//! trusted, so cruise control is disabled while they are seen (and for
//! [`IMPERSONATION_HOLD_US`] after the last one, then the class 2 recovery rule applies).

use scooter_bus::{MecuHeartbeat, MecuState, MecuVelocity, TvaCommand};

/// A cause stays present this long after the last foreign frame (choice: five MECU_Heartbeat
/// periods, so an impersonator sending only heartbeats keeps it present).
pub const IMPERSONATION_HOLD_US: u64 = 500_000;

/// True for the ids only the MECU sends.
pub const fn is_own_id(id: u16) -> bool {
    matches!(
        id,
        TvaCommand::ID | MecuState::ID | MecuVelocity::ID | MecuHeartbeat::ID
    )
}

/// Foreign frames with the MECU's ids, kept across steps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Impersonation {
    last_tva_command_us: Option<u64>,
    last_status_us: Option<u64>,
    frames: u32,
}

impl Impersonation {
    /// A frame with one of the MECU's ids was received at `now_us` (see [`is_own_id`]).
    pub fn on_own_id(&mut self, now_us: u64, id: u16) {
        self.frames = self.frames.saturating_add(1);
        if id == TvaCommand::ID {
            self.last_tva_command_us = Some(now_us);
        } else {
            self.last_status_us = Some(now_us);
        }
    }

    /// Cause of fail-safe ID 6: a foreign TVA_Command within the hold time.
    pub fn tva_command_spoofed(&self, now_us: u64) -> bool {
        within_hold(self.last_tva_command_us, now_us)
    }

    /// Cause of fail-safe ID 3: a foreign MECU status frame within the hold time.
    pub fn status_spoofed(&self, now_us: u64) -> bool {
        within_hold(self.last_status_us, now_us)
    }

    /// Foreign frames with the MECU's ids since power-up.
    pub fn frames(&self) -> u32 {
        self.frames
    }
}

fn within_hold(last_us: Option<u64>, now_us: u64) -> bool {
    last_us.is_some_and(|last| now_us.saturating_sub(last) <= IMPERSONATION_HOLD_US)
}

#[cfg(test)]
mod tests {
    use super::*;
    use scooter_bus::TpsPosition;

    #[test]
    fn own_ids_are_exactly_the_mecus_transmissions() {
        for id in [0x101, 0x110, 0x111, 0x183] {
            assert!(is_own_id(id), "{id:#x}");
        }
        assert!(!is_own_id(TpsPosition::ID));
    }

    #[test]
    fn causes_hold_then_lapse() {
        let mut seen = Impersonation::default();
        assert!(!seen.tva_command_spoofed(0) && !seen.status_spoofed(0));
        seen.on_own_id(1_000, MecuState::ID);
        assert!(seen.status_spoofed(1_000 + IMPERSONATION_HOLD_US));
        assert!(!seen.tva_command_spoofed(1_000));
        assert!(!seen.status_spoofed(1_001 + IMPERSONATION_HOLD_US));
        seen.on_own_id(2_000, TvaCommand::ID);
        assert!(seen.tva_command_spoofed(2_000));
        assert_eq!(seen.frames(), 2);
    }
}
