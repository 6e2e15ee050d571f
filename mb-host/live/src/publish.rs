//! Records to messages, as `mb-host convert` writes them: each CAN frame raw and decoded, the
//! semantic samples (an attitude also as `/imu/euler`), issues as `/events`.

use mb_convert::encoding::ChannelSchema;
use mb_convert::topics;
use mb_rides::decode;
use mb_rides::semantic::{Extractor, Sample};
use mb_rides::{HostFrame, Record};

use crate::server::Server;
use crate::LiveError;

/// Feeds records to the server.
pub struct Publisher {
    pub server: Server,
    samples: Vec<Sample>,
}

impl Publisher {
    /// Advertises every fixed topic and every DBC message's topic up front, so a client sees
    /// (and can subscribe to) them before their first message.
    pub fn new(mut server: Server) -> Result<Self, LiveError> {
        for topic in topics::FIXED {
            server.advertise(topic, |e| ChannelSchema::fixed(e, topic))?;
        }
        for spec in decode::messages() {
            let topic = topics::can_message_topic(spec);
            server.advertise(&topic, |e| Some(ChannelSchema::can_message(e, spec)))?;
        }
        Ok(Self {
            server,
            samples: Vec::with_capacity(4),
        })
    }

    /// Publishes the messages of one record at `time_ns`.
    pub fn record(&mut self, extractor: &mut Extractor, time_ns: u64, record: &Record) {
        self.samples.clear();
        let samples = &mut self.samples;
        match record {
            Record::Can(frame) => {
                let server = &mut self.server;
                publish_frame(server, time_ns, frame, extractor, samples);
            }
            r => extractor.feed_record(r, &mut |s| samples.push(s)),
        }
        for sample in &self.samples {
            let topic = topics::sample_topic(sample);
            self.server.publish(topic, time_ns, |c, b| {
                c.sample(b, time_ns, sample);
            });
            if let Sample::Attitude(a) = sample {
                self.server
                    .publish(topics::IMU_EULER, time_ns, |c, b| c.euler(b, a));
            }
        }
    }
}

fn publish_frame(
    server: &mut Server,
    time_ns: u64,
    frame: &HostFrame,
    extractor: &mut Extractor,
    samples: &mut Vec<Sample>,
) {
    server.publish(topics::CAN_RAW, time_ns, |c, b| c.can_raw(b, frame));
    let Some(msg) = decode::decode(frame) else {
        return;
    };
    let topic = topics::can_message_topic(msg.spec);
    let layout = topics::CanLayout::new(msg.spec);
    server.publish(&topic, time_ns, |c, b| c.can_message(b, &layout, &msg));
    extractor.feed_message(&msg, &mut |s| samples.push(s));
}
