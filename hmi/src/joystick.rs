//! The micro joystick in the throttle armature: five contacts (four directions and a press),
//! sampled as levels and debounced into one event per push.

/// One push of the joystick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// Cruise: set at the current speed, or resume a stored set speed.
    Up,
    /// Cruise: cancel.
    Down,
    /// Driving mode: original (at standstill).
    Left,
    /// Driving mode: velocity control (at standstill).
    Right,
    /// Recording: start, or stop a running recording.
    Press,
}

/// The contacts' levels at one sample (true = closed).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct JoystickLevels {
    pub up: bool,
    pub down: bool,
    pub left: bool,
    pub right: bool,
    pub press: bool,
}

impl JoystickLevels {
    /// The one closed contact; None when none or several are closed (a diagonal or a bounce
    /// is not a command).
    fn single(self) -> Option<Direction> {
        let all = [
            (self.up, Direction::Up),
            (self.down, Direction::Down),
            (self.left, Direction::Left),
            (self.right, Direction::Right),
            (self.press, Direction::Press),
        ];
        let mut closed = all.iter().filter(|(on, _)| *on).map(|(_, d)| *d);
        match (closed.next(), closed.next()) {
            (Some(d), None) => Some(d),
            _ => None,
        }
    }
}

/// Samples a direction must be stable for to count *(choice: at the board's 10 ms sampling,
/// 30 ms, longer than the contacts' bounce)*.
pub const STABLE_SAMPLES: u8 = 3;

/// Debouncer: a direction fires once when it has been the only closed contact for
/// [`STABLE_SAMPLES`] samples; it fires again only after the joystick returned to rest.
#[derive(Clone, Copy, Debug, Default)]
pub struct Joystick {
    candidate: Option<Direction>,
    stable: u8,
    fired: bool,
}

impl Joystick {
    /// A joystick at rest.
    pub const fn new() -> Self {
        Self {
            candidate: None,
            stable: 0,
            fired: false,
        }
    }

    /// One sample of the contacts; returns the push that completed with it.
    pub fn sample(&mut self, levels: JoystickLevels) -> Option<Direction> {
        let now = levels.single();
        if now != self.candidate {
            self.candidate = now;
            self.stable = 0;
            // Rest, or a change of direction, re-arms.
            self.fired = false;
        }
        let direction = self.candidate?;
        self.stable = self.stable.saturating_add(1);
        if self.stable >= STABLE_SAMPLES && !self.fired {
            self.fired = true;
            return Some(direction);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn up() -> JoystickLevels {
        JoystickLevels {
            up: true,
            ..Default::default()
        }
    }

    #[test]
    fn one_event_per_push_after_debounce() {
        let mut j = Joystick::new();
        assert_eq!(j.sample(up()), None);
        assert_eq!(j.sample(up()), None);
        assert_eq!(j.sample(up()), Some(Direction::Up));
        for _ in 0..50 {
            assert_eq!(j.sample(up()), None, "held: no repeat");
        }
        assert_eq!(j.sample(JoystickLevels::default()), None);
        let fired: usize = (0..3).filter(|_| j.sample(up()).is_some()).count();
        assert_eq!(fired, 1);
    }

    #[test]
    fn bounce_and_diagonals_do_not_fire() {
        let mut j = Joystick::new();
        // Contact bounce: closed for fewer samples than STABLE_SAMPLES each time.
        for _ in 0..10 {
            assert_eq!(j.sample(up()), None);
            assert_eq!(j.sample(up()), None);
            assert_eq!(j.sample(JoystickLevels::default()), None);
        }
        let diagonal = JoystickLevels {
            up: true,
            left: true,
            ..Default::default()
        };
        for _ in 0..10 {
            assert_eq!(j.sample(diagonal), None);
        }
    }
}
