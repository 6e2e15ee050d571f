//! A scripted bus for the HMI tests: the MECU's and the MB's frames at their DBC cycle times,
//! encoded by the scooter-bus codec with running alive counters.

#![allow(dead_code)]

use hmi::Hmi;
use scooter_bus::e2e::AliveCounter;
use scooter_bus::enums::NodeState;
use scooter_bus::messages::{
    MbEngine, MbHeartbeat, MbStatus, MecuHeartbeat, MecuState, MecuVelocity,
};
use scooter_bus::Frame;

/// What the other nodes send, held constant while [`Bus::run`] runs.
#[derive(Clone, Copy, Debug, Default)]
pub struct Traffic {
    pub state: Option<MecuState>,
    pub velocity: Option<MecuVelocity>,
    pub engine: Option<MbEngine>,
    pub status: Option<MbStatus>,
    pub mecu_alive: bool,
    pub mb_alive: bool,
}

#[derive(Default)]
pub struct Bus {
    pub now_us: u64,
    state: AliveCounter,
    velocity: AliveCounter,
    mecu_hb: AliveCounter,
    mb_hb: AliveCounter,
}

impl Bus {
    /// Runs `traffic` for `duration_us` in 10 ms steps, delivering it to `hmi` and collecting
    /// what the HMI sends.
    pub fn run(&mut self, hmi: &mut Hmi, traffic: &Traffic, duration_us: u64) -> Vec<(u64, Frame)> {
        let mut sent = Vec::new();
        let end = self.now_us + duration_us;
        while self.now_us < end {
            let t = self.now_us;
            let ms = t / 1000;
            let mut frames: Vec<Frame> = Vec::new();
            if ms % 20 == 0 {
                if let Some(mut s) = traffic.state {
                    s.counter = self.state.next_value();
                    frames.push(s.encode());
                }
                if let Some(mut v) = traffic.velocity {
                    v.counter = self.velocity.next_value();
                    frames.push(v.encode());
                }
            }
            if ms % 100 == 0 {
                if traffic.mecu_alive {
                    frames.push(
                        MecuHeartbeat {
                            counter: self.mecu_hb.next_value(),
                            node_state: NodeState::Operational,
                            ..Default::default()
                        }
                        .encode(),
                    );
                }
                if traffic.mb_alive {
                    frames.push(
                        MbHeartbeat {
                            counter: self.mb_hb.next_value(),
                            node_state: NodeState::Operational,
                            ..Default::default()
                        }
                        .encode(),
                    );
                }
                if let Some(e) = traffic.engine {
                    frames.push(e.encode());
                }
            }
            if ms % 200 == 0 {
                if let Some(s) = traffic.status {
                    frames.push(s.encode());
                }
            }
            for f in frames {
                hmi.on_frame(t, f.id, f.payload());
            }
            hmi.poll(t, |f| sent.push((t, f)));
            self.now_us += 10_000;
        }
        sent
    }
}
