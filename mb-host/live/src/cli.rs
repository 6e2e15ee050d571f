//! `mb-host live`: arguments and entry point; `mb-host`'s main prints the returned error and
//! picks the exit status.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use clap::Args;
use mb_rides::Outcome;

use crate::publish::Publisher;
use crate::server::Server;
use crate::source::{Interface, Replay};
use crate::{Encoding, LiveError, LiveOptions};

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["iface", "replay"])))]
pub struct LiveArgs {
    /// Address to serve the Foxglove WebSocket protocol on; in Foxglove: Open connection ->
    /// Foxglove WebSocket -> ws://ADDR. 127.0.0.1:8765 serves this machine only,
    /// 0.0.0.0:8765 the network too.
    #[arg(long, default_value = "127.0.0.1:8765")]
    pub listen: SocketAddr,
    /// SocketCAN interface to decode as frames arrive (can0, vcan0, ...).
    #[arg(long)]
    pub iface: Option<String>,
    /// Recorded logs to play at their own timing (anything `convert` reads).
    #[arg(long, num_args = 1..)]
    pub replay: Vec<PathBuf>,
    /// Replay speed: 2 plays twice as fast as recorded.
    #[arg(long, default_value_t = 1.0, requires = "replay")]
    pub speed: f64,
    /// Replay: start over at the end, until stopped (Ctrl-C).
    #[arg(long = "loop", requires = "replay")]
    pub looped: bool,
    /// Replay: wait until a client has subscribed before the first message.
    #[arg(long, requires = "replay")]
    pub wait_for_client: bool,
    /// Message encoding, as for `convert`.
    #[arg(long, value_enum, default_value_t = Encoding::Json)]
    pub encoding: Encoding,
    /// Messages queued per client before its oldest are dropped (a slow client never blocks).
    #[arg(long, default_value_t = 8192)]
    pub backlog: usize,
}

fn stop_flag() -> Arc<AtomicBool> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        // A second signal ends the process at once.
        let _ = signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&flag))
            .and_then(|_| signal_hook::flag::register(sig, Arc::clone(&flag)));
    }
    flag
}

pub fn run_live(args: LiveArgs) -> Result<Outcome, LiveError> {
    let options = LiveOptions {
        encoding: args.encoding,
        backlog: args.backlog.max(1),
        ..LiveOptions::new(args.listen)
    };
    let stop = stop_flag();
    let server = Server::start(&options)?;
    let mut publisher = Publisher::new(server)?;
    let summary = match &args.iface {
        Some(iface) => Interface {
            iface: iface.clone(),
        }
        .run(&mut publisher, &stop)?,
        None => Replay {
            inputs: args.replay.clone(),
            speed: args.speed,
            looped: args.looped,
            wait_for_client: args.wait_for_client,
        }
        .run(&mut publisher, &stop)?,
    };
    let _ = summary;
    // The end of a replay leaves the server up (clients keep the last values) until stopped.
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    publisher.server.stop();
    Ok(Outcome::Complete)
}
