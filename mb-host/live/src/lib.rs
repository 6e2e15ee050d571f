//! `mb-live`: `mb-host live`, the bus and the ride in Foxglove while they happen.
//!
//! A Foxglove WebSocket server (`foxglove.websocket.v1`, the official `foxglove` SDK's server)
//! with the topics and schemas of `mb-host convert`, in either encoding: every message comes
//! from `mb-convert`'s one definition per topic ([`mb_convert::encoding`]). The frames come
//! from a SocketCAN interface as they arrive ([`source::Interface`]) or from recorded logs
//! played at their own timing ([`source::Replay`]); [`publish::Publisher`] turns each record
//! into its messages, as `convert` does.
//!
//! Clients connect, subscribe, disconnect and reconnect at any time. Each client has a bounded
//! queue (the SDK's message backlog, [`LiveOptions::backlog`] messages): a client that does not
//! keep up loses its oldest queued messages, never blocks the source and never makes the
//! server's memory grow. The SDK (0.25) logs that a client's queue is full but exposes no count
//! of the messages it dropped.

pub mod cli;
pub mod publish;
pub mod server;
pub mod source;

use std::net::SocketAddr;

pub use cli::{run_live, LiveArgs};
pub use mb_convert::encoding::Encoding;

/// Server options.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    pub listen: SocketAddr,
    pub encoding: Encoding,
    /// Messages queued per client before its oldest are dropped.
    pub backlog: usize,
}

impl LiveOptions {
    pub fn new(listen: SocketAddr) -> Self {
        Self {
            listen,
            encoding: Encoding::Json,
            backlog: 8192,
        }
    }
}

/// Why `live` failed.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("listening on {addr}")]
    Listen {
        addr: SocketAddr,
        #[source]
        error: foxglove::FoxgloveError,
    },
    #[error("topic {topic}: creating its channel")]
    Channel {
        topic: String,
        #[source]
        error: foxglove::FoxgloveError,
    },
    #[error("topic {topic}: its schema")]
    Schema {
        topic: String,
        #[source]
        error: mb_convert::protobuf::ProtoError,
    },
    #[error(transparent)]
    Discover(#[from] mb_rides::DiscoverError),
    #[error("CAN interface {iface}")]
    Interface {
        iface: String,
        #[source]
        error: std::io::Error,
    },
}
