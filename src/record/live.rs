//! The Foxglove WebSocket server (`drive --foxglove [ADDR]`): the run's channels live, with the
//! MCAP file's topics, schemas and messages ([`super::mcap::channel_defs`],
//! [`super::mcap::FrameEncoder`]), so that Foxglove's 3D, plot and state panels show the run as
//! it happens; and, when the run takes commands, what clients publish:
//!
//! - `/cmd_vel`: `geometry_msgs/Twist` in JSON, as Foxglove's Teleop panel sends it
//!   (`{"linear": {"x": …, "y": …, "z": …}, "angular": {"x": …, "y": …, "z": …}}`): linear.x
//!   forward and linear.y sideways speed (m/s), angular.z the yaw rate (rad/s). A malformed or
//!   out-of-range message is reported once and ignored; the run goes on.
//! - the parameter `gait` (a string, one of the drive's gaits): the gait to change to.
//!
//! The server listens on 127.0.0.1 unless told otherwise. Clients come and go without touching
//! the run: a viewer that subscribes late gets the robot's geometry again with the next frame.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use foxglove::websocket::{Capability, ChannelView, Client, ClientChannel, Parameter, ParameterValue, ServerListener};
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};

use super::mcap::{channel_defs, FrameEncoder, Topic, TOPIC_ROBOT};
use super::{Frame, Recorder, RunMeta, Scene};
use crate::error::{Error, Result};
use crate::gait::Gait;
use crate::sim::LiveEvent;
use crate::world::command::Command;

/// The velocity command channel a client publishes.
pub const TOPIC_CMD_VEL: &str = "/cmd_vel";
/// The gait parameter.
pub const PARAM_GAIT: &str = "gait";
/// The default address: loopback, Foxglove's usual port.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// What clients asked, for the run to take at its next tick.
#[derive(Default)]
pub struct Inbox {
    events: Mutex<VecDeque<LiveEvent>>,
    /// Whether the run takes commands (a drive) or only shows itself.
    accepts: bool,
    /// The gait in force, as the `gait` parameter reads.
    gait: Mutex<String>,
    warned_malformed: AtomicBool,
    warned_refused: AtomicBool,
    resend_robot: AtomicBool,
    /// One-line warnings for the run to print (the server's threads do not print).
    warnings: Mutex<Vec<String>>,
}

impl Inbox {
    /// The next event a client asked for.
    pub fn pop(&self) -> Option<LiveEvent> {
        self.events.lock().ok()?.pop_front()
    }

    /// Warnings since the last call (each kind once per run).
    pub fn take_warnings(&self) -> Vec<String> {
        self.warnings.lock().map(|mut w| std::mem::take(&mut *w)).unwrap_or_default()
    }

    /// The gait in force (the `gait` parameter's value).
    pub fn set_gait(&self, g: Gait) {
        if let Ok(mut s) = self.gait.lock() {
            *s = g.name().into();
        }
    }

    fn warn_once(&self, flag: &AtomicBool, text: String) {
        if !flag.swap(true, Ordering::Relaxed) {
            if let Ok(mut w) = self.warnings.lock() {
                w.push(format!("{text} (ignored; further ones not reported)"));
            }
        }
    }

    fn push(&self, ev: LiveEvent) {
        if let Ok(mut q) = self.events.lock() {
            q.push_back(ev);
        }
    }

    /// A `/cmd_vel` payload.
    pub fn take_twist(&self, payload: &[u8]) {
        if !self.accepts {
            self.warn_once(&self.warned_refused, "foxglove: a client published on /cmd_vel, but this run takes no commands (use `quadcpg drive --foxglove`)".into());
            return;
        }
        match twist(payload) {
            Ok(c) => self.push(LiveEvent::Command(c)),
            Err(e) => self.warn_once(&self.warned_malformed, format!("foxglove: a malformed /cmd_vel message: {e}")),
        }
    }
}

/// A `geometry_msgs/Twist` in JSON as a velocity command: linear.x, linear.y, angular.z
/// (missing components are 0), each within [`crate::world::command::LIMITS`].
pub fn twist(payload: &[u8]) -> std::result::Result<Command, String> {
    // Every component is read (a wrong type is an error); linear.z and angular.x, y are unused.
    #[derive(serde::Deserialize, Default)]
    #[serde(default)]
    #[allow(dead_code)]
    struct V3 {
        x: f64,
        y: f64,
        z: f64,
    }
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Twist {
        #[serde(default)]
        linear: V3,
        #[serde(default)]
        angular: V3,
    }
    let t: Twist = serde_json::from_slice(payload).map_err(|e| format!("expected a geometry_msgs/Twist as JSON: {e}"))?;
    let c = Command { vx_mps: t.linear.x, vy_mps: t.linear.y, yaw_rate_radps: t.angular.z };
    c.check()?;
    Ok(c)
}

struct Listener(Arc<Inbox>);

impl ServerListener for Listener {
    fn on_message_data(&self, _client: Client, channel: &ClientChannel, payload: &[u8]) {
        if channel.topic == TOPIC_CMD_VEL {
            self.0.take_twist(payload);
        }
    }

    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        if channel.topic() == TOPIC_ROBOT {
            self.0.resend_robot.store(true, Ordering::Relaxed);
        }
    }

    #[allow(deprecated)]
    fn on_get_parameters(&self, _client: Client, _names: Vec<String>, _request_id: Option<&str>) -> Vec<Parameter> {
        vec![gait_parameter(&self.0)]
    }

    #[allow(deprecated)]
    fn on_set_parameters(&self, _client: Client, parameters: Vec<Parameter>, _request_id: Option<&str>) -> Vec<Parameter> {
        for p in parameters.iter().filter(|p| p.name == PARAM_GAIT) {
            let name = match &p.value {
                Some(ParameterValue::String(s)) => s.as_str(),
                _ => {
                    self.0.warn_once(&self.0.warned_malformed, "foxglove: the gait parameter must be a string (a gait's name)".into());
                    continue;
                }
            };
            match name.parse::<Gait>() {
                Ok(g) if g != Gait::Paper && self.0.accepts => self.0.push(LiveEvent::Gait(g)),
                Ok(_) if !self.0.accepts => self.0.warn_once(&self.0.warned_refused, "foxglove: a client set the gait, but this run takes no commands".into()),
                _ => self.0.warn_once(&self.0.warned_malformed, format!("foxglove: the gait parameter: not a gait to drive: '{name}'")),
            }
        }
        vec![gait_parameter(&self.0)]
    }
}

fn gait_parameter(inbox: &Inbox) -> Parameter {
    let g = inbox.gait.lock().map(|g| g.clone()).unwrap_or_default();
    Parameter { name: PARAM_GAIT.into(), r#type: None, value: Some(ParameterValue::String(g)) }
}

/// `HOST:PORT`, `:PORT` or `PORT` (host 127.0.0.1).
pub fn parse_addr(text: &str) -> Result<(String, u16)> {
    let bad = || Error::input(format!("--foxglove: expects HOST:PORT, :PORT or PORT, got '{text}'"));
    let (host, port) = match text.rsplit_once(':') {
        Some((h, p)) => (if h.is_empty() { "127.0.0.1" } else { h }, p),
        None => ("127.0.0.1", text),
    };
    let port: u16 = port.parse().map_err(|_| bad())?;
    if host.is_empty() || host.contains(char::is_whitespace) {
        return Err(bad());
    }
    Ok((host.trim_matches(['[', ']']).to_string(), port))
}

/// The server and its channels: a [`Recorder`] that logs each frame to the clients.
pub struct FoxgloveLive {
    /// Keeps the server up while the sink lives.
    handle: Option<WebSocketServerHandle>,
    /// Channels in [`Topic`] order.
    channels: Vec<Arc<RawChannel>>,
    enc: Option<FrameEncoder>,
    inbox: Arc<Inbox>,
    port: u16,
    host: String,
    _ctx: Arc<Context>,
}

impl FoxgloveLive {
    /// Listen on `addr` (`HOST:PORT`; port 0: any free port). `accepts`: the run takes
    /// commands from clients (a drive). A port in use is an input error naming it.
    pub fn start(addr: &str, accepts: bool, gait: Gait) -> Result<Self> {
        let (host, port) = parse_addr(addr)?;
        let ctx = Context::new();
        let mut channels = Vec::new();
        for d in channel_defs().map_err(|e| Error::runtime(format!("foxglove: {e}")))? {
            let schema = Schema::new(d.schema_name.clone(), d.schema_encoding.clone(), d.schema.clone());
            let ch = ctx
                .channel_builder(d.topic)
                .message_encoding(d.message_encoding.clone())
                .schema(schema)
                .build_raw()
                .map_err(|e| Error::runtime(format!("foxglove: channel {}: {e}", d.topic)))?;
            channels.push(ch);
        }
        let inbox = Arc::new(Inbox { accepts, ..Default::default() });
        inbox.set_gait(gait);
        let mut caps = vec![Capability::Parameters];
        if accepts {
            caps.push(Capability::ClientPublish);
        }
        let server = WebSocketServer::new()
            .name(format!("quadcpg {}", env!("CARGO_PKG_VERSION")))
            .bind(host.clone(), port)
            .capabilities(caps)
            .supported_encodings(["json"])
            .listener(Arc::new(Listener(inbox.clone())))
            .context(&ctx);
        let handle = server.start_blocking().map_err(|e| match e {
            foxglove::FoxgloveError::Bind(io) => Error::input(format!("--foxglove: cannot listen on {host}:{port}: {io}")),
            other => Error::runtime(format!("--foxglove: the server did not start on {host}:{port}: {other}")),
        })?;
        let port = handle.port();
        Ok(FoxgloveLive { handle: Some(handle), channels, enc: None, inbox, port, host, _ctx: ctx })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// `ws://HOST:PORT`.
    pub fn url(&self) -> String {
        format!("ws://{}:{}", self.host, self.port)
    }

    /// What the clients ask (the drive's live input reads it).
    pub fn inbox(&self) -> Arc<Inbox> {
        self.inbox.clone()
    }
}

impl Recorder for FoxgloveLive {
    fn begin(&mut self, scene: &Scene, _meta: &RunMeta) -> Result<()> {
        self.enc = Some(FrameEncoder::new(scene).map_err(|e| Error::runtime(format!("foxglove: {e}")))?);
        Ok(())
    }

    fn record(&mut self, frame: &Frame<'_>) -> Result<()> {
        let Some(enc) = &mut self.enc else { return Ok(()) };
        if self.inbox.resend_robot.swap(false, Ordering::Relaxed) {
            enc.resend_robot();
        }
        let channels = &self.channels;
        enc.frame(frame, &mut |topic: Topic, ns: u64, data: &[u8]| -> std::io::Result<()> {
            let ch = &channels[topic as usize];
            if ch.has_sinks() {
                ch.log_with_meta(data, PartialMetadata { log_time: Some(ns) });
            }
            Ok(())
        })
        .map_err(|e| Error::runtime(format!("foxglove: {e}")))
    }

    fn take_warnings(&mut self) -> Vec<String> {
        self.inbox.take_warnings()
    }
}

impl Drop for FoxgloveLive {
    fn drop(&mut self) {
        if let Some(h) = self.handle.take() {
            // Let the server close its connections; do not wait for the clients.
            let _ = h.stop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twists_are_commands_and_bad_ones_are_refused() {
        let c = twist(br#"{"linear":{"x":0.3,"y":-0.1,"z":0},"angular":{"x":0,"y":0,"z":0.5}}"#).unwrap();
        assert_eq!(c.as_array(), [0.3, -0.1, 0.5]);
        assert_eq!(twist(br#"{"angular":{"z":-0.2}}"#).unwrap().as_array(), [0.0, 0.0, -0.2]);
        for bad in [&br"{"[..], br#"{"linear":{"x":"fast"}}"#, br#"{"linear":{"x":9}}"#, br#"{"speed":1}"#, br"[1,2]"] {
            assert!(twist(bad).is_err(), "{}", String::from_utf8_lossy(bad));
        }
    }

    #[test]
    fn addresses_default_to_loopback() {
        assert_eq!(parse_addr("8765").unwrap(), ("127.0.0.1".into(), 8765));
        assert_eq!(parse_addr(":0").unwrap(), ("127.0.0.1".into(), 0));
        assert_eq!(parse_addr("0.0.0.0:9000").unwrap(), ("0.0.0.0".into(), 9000));
        assert!(parse_addr("host:port").is_err());
        assert!(parse_addr("99999").is_err());
    }
}
