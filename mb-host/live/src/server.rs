//! The WebSocket server and its channels: one per topic, created with the topic's schema in
//! the session's encoding.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{
    ChannelBuilder, Context, PartialMetadata, RawChannel, WebSocketServer, WebSocketServerHandle,
};
use mb_convert::encoding::{ChannelSchema, Codec, Encoding};

use crate::{LiveError, LiveOptions};

/// Counts subscriptions, so a replay can wait for its first viewer.
#[derive(Default)]
struct Subscriptions {
    count: AtomicU64,
}

impl ServerListener for Subscriptions {
    fn on_subscribe(&self, _client: Client, _channel: ChannelView) {
        self.count.fetch_add(1, Ordering::SeqCst);
    }
}

/// A channel and the codec its messages are written with.
struct Topic {
    channel: Arc<RawChannel>,
    codec: Codec,
}

/// The running server.
pub struct Server {
    context: Arc<Context>,
    handle: Option<WebSocketServerHandle>,
    encoding: Encoding,
    topics: HashMap<String, Topic>,
    subscriptions: Arc<Subscriptions>,
    buf: Vec<u8>,
    published: u64,
}

impl Server {
    /// Starts listening (the SDK runs the protocol on its own threads).
    pub fn start(options: &LiveOptions) -> Result<Server, LiveError> {
        let context = Context::new();
        let subscriptions = Arc::new(Subscriptions::default());
        let handle = WebSocketServer::new()
            .name("mb-host live")
            .bind(options.listen.ip().to_string(), options.listen.port())
            .context(&context)
            .message_backlog_size(options.backlog)
            .listener(subscriptions.clone())
            .start_blocking()
            .map_err(|error| LiveError::Listen {
                addr: options.listen,
                error,
            })?;
        Ok(Server {
            context,
            handle: Some(handle),
            encoding: options.encoding,
            topics: HashMap::new(),
            subscriptions,
            buf: Vec::with_capacity(256),
            published: 0,
        })
    }

    /// The port the server listens on (the one asked for, or the one the system chose for 0).
    pub fn port(&self) -> u16 {
        self.handle.as_ref().map_or(0, WebSocketServerHandle::port)
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.handle
            .as_ref()
            .map_or(0, WebSocketServerHandle::client_count)
    }

    /// Subscriptions made so far, over every client.
    pub fn subscriptions(&self) -> u64 {
        self.subscriptions.count.load(Ordering::SeqCst)
    }

    /// Messages published so far.
    pub fn published(&self) -> u64 {
        self.published
    }

    /// Advertises `topic` with `schema` (the first time it is seen).
    pub fn advertise(
        &mut self,
        topic: &str,
        schema: impl FnOnce(Encoding) -> Option<Result<ChannelSchema, mb_convert::protobuf::ProtoError>>,
    ) -> Result<(), LiveError> {
        if self.topics.contains_key(topic) {
            return Ok(());
        }
        let Some(schema) = schema(self.encoding) else {
            return Ok(());
        };
        let schema = schema.map_err(|error| LiveError::Schema {
            topic: topic.to_string(),
            error,
        })?;
        let channel = ChannelBuilder::new(topic)
            .context(&self.context)
            .message_encoding(schema.encoding.message_encoding())
            .schema(foxglove::Schema::new(
                schema.name.clone(),
                schema.encoding.schema_encoding(),
                schema.data.clone(),
            ))
            .build_raw()
            .map_err(|error| LiveError::Channel {
                topic: topic.to_string(),
                error,
            })?;
        self.topics.insert(
            topic.to_string(),
            Topic {
                channel,
                codec: schema.codec,
            },
        );
        Ok(())
    }

    /// Publishes a message on an advertised `topic` at `time_ns`, its payload appended by
    /// `encode` with the topic's codec. Nothing is encoded when no client subscribes to it.
    pub fn publish(
        &mut self,
        topic: &str,
        time_ns: u64,
        encode: impl FnOnce(&Codec, &mut Vec<u8>),
    ) {
        let Some(t) = self.topics.get(topic) else {
            return;
        };
        if !t.channel.has_sinks() {
            return;
        }
        self.buf.clear();
        encode(&t.codec, &mut self.buf);
        t.channel.log_with_meta(
            &self.buf,
            PartialMetadata {
                log_time: Some(time_ns),
            },
        );
        self.published += 1;
    }

    /// Stops the server (clients are disconnected).
    pub fn stop(&mut self) {
        if let Some(handle) = self.handle.take() {
            handle.stop().wait_blocking();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop();
    }
}
