//! The nodes' logs on `/rosout` (`rcl_interfaces/msg/Log`) as well as on stderr, so that
//! `rqt_console` and `ros2 topic echo /rosout` see them: a tracing layer that forwards every
//! event passing the log filter to the rosout writer of the process's node.

#[cfg(not(feature = "zenoh"))]
use ros2_client::builtin_interfaces::Time;
#[cfg(not(feature = "zenoh"))]
use ros2_client::dds::{NodeLoggingHandle as Handle, RosoutRaw};
use ros2_client::log::LogLevel;
#[cfg(feature = "zenoh")]
use ros2_client::zenoh::Logger as Handle;
use std::cell::Cell;
use std::fmt::Write as _;
use std::sync::Mutex;
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, Layer};

/// The node whose rosout writer takes the logs (set when the node is made; a world that
/// builds its participant again sets it again).
static HANDLE: Mutex<Option<Handle>> = Mutex::new(None);

thread_local! {
    /// Set while an event is being forwarded: the writer's own logging is not forwarded.
    static FORWARDING: Cell<bool> = const { Cell::new(false) };
}

/// Sends this process's logs to `node`'s `/rosout` from now on.
pub fn attach(handle: Handle) {
    *HANDLE.lock().unwrap_or_else(|e| e.into_inner()) = Some(handle);
}

/// Stops sending logs to `/rosout` (the node is going).
pub fn detach() {
    *HANDLE.lock().unwrap_or_else(|e| e.into_inner()) = None;
}

/// The tracing layer that forwards events to `/rosout`.
pub struct RosoutLayer;

/// An event's message and its other fields as `key=value`.
#[derive(Default)]
struct Text(String, String);

impl Visit for Text {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        } else {
            let _ = write!(self.1, " {}={value:?}", field.name());
        }
    }

    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.0.push_str(value);
        } else {
            let _ = write!(self.1, " {}={value}", field.name());
        }
    }
}

impl<S: Subscriber> Layer<S> for RosoutLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        if FORWARDING.with(Cell::get) {
            return;
        }
        let Ok(guard) = HANDLE.try_lock() else { return };
        let Some(handle) = guard.as_ref() else { return };
        let meta = event.metadata();
        let level = match *meta.level() {
            Level::ERROR => LogLevel::Error,
            Level::WARN => LogLevel::Warn,
            Level::INFO => LogLevel::Info,
            _ => LogLevel::Debug,
        };
        let mut text = Text::default();
        event.record(&mut text);
        text.0.push_str(&text.1);
        FORWARDING.with(|f| f.set(true));
        #[cfg(not(feature = "zenoh"))]
        handle.rosout_raw(
            Time::now(),
            level,
            handle.base_name(),
            &text.0,
            meta.file().unwrap_or(""),
            meta.target(),
            meta.line().unwrap_or(0),
        );
        #[cfg(feature = "zenoh")]
        handle.log_at(
            level,
            &text.0,
            meta.file().unwrap_or(""),
            meta.target(),
            meta.line().unwrap_or(0),
        );
        FORWARDING.with(|f| f.set(false));
    }
}
