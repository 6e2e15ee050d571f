//! `/hmi/dashboard`: the HMI's screen as the rider saw it, rendered by the HMI's own code
//! (`hmi` crate) from the logged CAN frames: the same decoding, E2E checks, timeouts, eco-score
//! and drawing as the firmware, fed with each session's frames in log-time order. One PNG
//! (`foxglove.CompressedImage`) every [`PERIOD_NS`] of log time while frames arrive; a gap in
//! the log gives no images, as the box saw nothing.

use hmi::screen::Screen;
use mb_rides::scooter_bus::enums::DrivingModeRequest;
use mb_rides::scooter_bus::messages::HmiCommand;

/// Image period: 5 Hz.
pub const PERIOD_NS: u64 = 200_000_000;

/// One session's dashboard.
#[derive(Debug)]
pub struct Dashboard {
    dashboard: hmi::Dashboard,
    /// The mode the HMI asked for, from its own logged `HMI_Command` frames.
    mode_request: DrivingModeRequest,
    next_ns: Option<u64>,
    /// The last image's screen and PNG: an unchanged screen is not rendered again.
    last: Option<(Screen, std::rc::Rc<Vec<u8>>)>,
}

impl Default for Dashboard {
    fn default() -> Self {
        Self {
            dashboard: hmi::Dashboard::new(hmi::eco::ORIGINAL_MODE_REFERENCE),
            mode_request: DrivingModeRequest::None,
            next_ns: None,
            last: None,
        }
    }
}

impl Dashboard {
    /// [`Self::on_frame`] for a logged frame; extended, remote and error frames are not the
    /// scooter bus's and pass by.
    pub fn on_host_frame(
        &mut self,
        t_ns: u64,
        frame: &mb_rides::HostFrame,
    ) -> Option<std::rc::Rc<Vec<u8>>> {
        if frame.extended || frame.rtr || frame.error {
            return None;
        }
        let id = u16::try_from(frame.id).ok()?;
        self.on_frame(t_ns, id, frame.payload())
    }

    /// A standard-id CAN frame logged at `t_ns`; returns the PNG of the screen when an image
    /// is due.
    pub fn on_frame(&mut self, t_ns: u64, id: u16, data: &[u8]) -> Option<std::rc::Rc<Vec<u8>>> {
        let now_us = t_ns / 1000;
        self.dashboard.on_frame(now_us, id, data);
        if id == HmiCommand::ID {
            if let Ok(c) = HmiCommand::decode(data) {
                self.mode_request = c.driving_mode_request;
            }
        }
        let next = *self.next_ns.get_or_insert(t_ns);
        if t_ns < next {
            return None;
        }
        // After a gap, the next slot after this frame, not a burst of the missed ones.
        self.next_ns = Some(next + ((t_ns - next) / PERIOD_NS + 1) * PERIOD_NS);
        let screen = self.dashboard.screen(now_us, self.mode_request);
        if let Some((last, png)) = &self.last {
            if *last == screen {
                return Some(std::rc::Rc::clone(png));
            }
        }
        let png = std::rc::Rc::new(hmi::png::render_png(&screen));
        self.last = Some((screen, std::rc::Rc::clone(&png)));
        Some(png)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mb_rides::scooter_bus::messages::MbStatus;

    #[test]
    fn five_images_per_second_and_none_in_a_gap() {
        let mut d = Dashboard::default();
        let frame = MbStatus::default().encode();
        let mut images = Vec::new();
        // 2 s of frames every 10 ms, a 5 s gap, 1 s more.
        let times = (0..200u64)
            .map(|i| i * 10_000_000)
            .chain((0..100).map(|i| 7_000_000_000 + i * 10_000_000));
        for t in times {
            if d.on_frame(t, frame.id, frame.payload()).is_some() {
                images.push(t);
            }
        }
        assert_eq!(images.len(), 10 + 5, "{images:?}");
        assert!(images
            .iter()
            .all(|t| !(2_000_000_000..7_000_000_000).contains(t)));
        let png = d
            .on_frame(8_000_000_000, frame.id, frame.payload())
            .unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
}
