//! The services of one trio, under a namespace, opened with explicit limits.
//!
//! Channels (publish-subscribe): `<ns>/state` (plant to all), `<ns>/command` (controller to
//! plant), `<ns>/telemetry` (controller to monitor), `<ns>/estop` (anyone the trio's user runs,
//! up to [`MAX_ESTOP_SENDERS`], to the plant) and `<ns>/estop_ack` (the plant's answers).
//! Events, where a process sleeps until data arrives: `<ns>/state_ready` (a controller waking
//! on the sample, and lockstep), `<ns>/command_ready` (lockstep) and `<ns>/estop_ready` (the
//! plant's e-stop thread, woken by a sender).
//!
//! Every other channel takes one publisher. Subscribers get a buffer of their own choosing up
//! to [`MAX_BUFFER`]; publishers overwrite the oldest sample of a full buffer (safe overflow),
//! so a stalled monitor loses samples (and counts the gaps) but never blocks the loop.
//!
//! Only the trio's user reaches them: iceoryx2's configuration is built here, in code (no
//! configuration file is read), rooted in the private directory of [`crate::root`], with a
//! per-uid prefix for the shared-memory segments. iceoryx2 accepts an existing service whose
//! limits are at least the ones asked for; the trio asks for exact ones, so every service is
//! checked after it is opened and refused ([`WireError::Foreign`]) when its settings differ:
//! a service pre-created with a second publisher slot would let a second commander in.

use crate::payload::{CommandV1, EstopAckV1, EstopV1, StateV1, TelemetryV2};
use crate::root;
use iceoryx2::node::NodeCreationFailure;
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::notifier::NotifierCreateError;
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::{event, publish_subscribe};
use safefile::FileError;

/// Largest subscriber buffer a channel offers (samples).
pub const MAX_BUFFER: usize = 4096;
/// Most subscribers per channel (monitor, controller, tests, a spare).
pub const MAX_SUBSCRIBERS: usize = 4;
/// Most nodes on one channel.
pub const MAX_NODES: usize = 8;
/// Most e-stop senders at once (`puma-estop` runs, dashboards, C programs).
pub const MAX_ESTOP_SENDERS: usize = 4;
/// Largest subscriber buffer of the e-stop channels: a request is rare, and a sender's
/// segment stays small (it is mapped, and locked under mlockall, when a sender appears).
pub const ESTOP_BUFFER: usize = 16;

/// The zero-copy service type of the trio (inter-process).
pub type Ipc = ipc::Service;

/// Who is opening the channels (names the node `<ns>/<role>`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The plant emulator.
    Plant,
    /// The plant's e-stop thread.
    PlantEstop,
    /// The controller.
    Controller,
    /// The monitor.
    Monitor,
    /// A test or tool.
    Probe,
}

impl Role {
    fn name(self) -> &'static str {
        match self {
            Self::Plant => "plant",
            Self::PlantEstop => "plant-estop",
            Self::Controller => "controller",
            Self::Monitor => "monitor",
            Self::Probe => "probe",
        }
    }
}

/// What can go wrong on the wire. Each variant carries iceoryx2's own error, typed, so that a
/// caller matches on what happened rather than on a message.
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    /// The namespace is not a valid iceoryx2 name.
    #[error(
        "namespace `{0}`: must be a non-empty name of letters, digits, '_', '-' (it prefixes the service names)"
    )]
    BadNamespace(String),
    /// The private root cannot be used.
    #[error(
        "the trio's runtime directory: {0} (another user could enter the trio's channels there: remove it, or name another with PUMA_RUNTIME_DIR)"
    )]
    Root(#[from] FileError),
    /// The node could not be created.
    #[error("creating the iceoryx2 node `{name}`: {error:?}")]
    Node {
        /// Node name.
        name: String,
        /// iceoryx2's error.
        error: NodeCreationFailure,
    },
    /// A service exists with settings other than the trio's (someone else created it).
    #[error(
        "service `{service}` exists with settings other than the trio's ({found}; the trio's: {expected}): another program created it; refused (stop that program, or use another --ns)"
    )]
    Foreign {
        /// Service name.
        service: String,
        /// The settings found.
        found: String,
        /// The trio's.
        expected: String,
    },
    /// A service exists with another payload schema or settings.
    #[error(
        "payload schema mismatch on service `{service}`: it exists with another payload type or settings (a peer built from another version of the contract?): {error:?}"
    )]
    Incompatible {
        /// Service name.
        service: String,
        /// iceoryx2's error.
        error: PublishSubscribeOpenError,
    },
    /// A publish-subscribe service could not be opened or created.
    #[error("opening service `{service}`: {error:?}")]
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's error.
        error: PublishSubscribeOpenOrCreateError,
    },
    /// An event service could not be opened or created.
    #[error("opening event service `{service}`: {error:?}")]
    Event {
        /// Service name.
        service: String,
        /// iceoryx2's error.
        error: EventOpenOrCreateError,
    },
    /// The channel already has its publisher: another plant or controller runs on this namespace.
    #[error(
        "service `{service}` already has its publisher: another {who} is running on namespace `{ns}` (stop it, or use another --ns)"
    )]
    PublisherTaken {
        /// Service name.
        service: String,
        /// Which process owns it.
        who: &'static str,
        /// The namespace.
        ns: String,
    },
    /// A publisher could not be created.
    #[error("creating a publisher on `{service}`: {error:?}")]
    Publisher {
        /// Service name.
        service: String,
        /// iceoryx2's error.
        error: PublisherCreateError,
    },
    /// A subscriber could not be created.
    #[error("creating a subscriber on `{service}`: {error:?}")]
    Subscriber {
        /// Service name.
        service: String,
        /// iceoryx2's error.
        error: SubscriberCreateError,
    },
    /// A notifier could not be created.
    #[error("creating a notifier on `{service}`: {error:?}")]
    Notifier {
        /// Service name.
        service: String,
        /// iceoryx2's error.
        error: NotifierCreateError,
    },
    /// A listener could not be created.
    #[error("creating a listener on `{service}`: {error:?}")]
    Listener {
        /// Service name.
        service: String,
        /// iceoryx2's error.
        error: ListenerCreateError,
    },
}

/// The services of one trio, and the node that holds them.
pub struct Channels {
    ns: String,
    /// The iceoryx2 node (`<ns>/<role>`).
    pub node: Node<Ipc>,
    state: publish_subscribe::PortFactory<Ipc, StateV1, ()>,
    command: publish_subscribe::PortFactory<Ipc, CommandV1, ()>,
    telemetry: publish_subscribe::PortFactory<Ipc, TelemetryV2, ()>,
    estop: publish_subscribe::PortFactory<Ipc, EstopV1, ()>,
    estop_ack: publish_subscribe::PortFactory<Ipc, EstopAckV1, ()>,
    state_ready: event::PortFactory<Ipc>,
    command_ready: event::PortFactory<Ipc>,
    estop_ready: event::PortFactory<Ipc>,
}

impl std::fmt::Debug for Channels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Channels").field("ns", &self.ns).finish_non_exhaustive()
    }
}

fn service_name(ns: &str, channel: &str) -> Result<ServiceName, WireError> {
    format!("{ns}/{channel}").as_str().try_into().map_err(|_| WireError::BadNamespace(ns.to_owned()))
}

fn valid_namespace(ns: &str) -> bool {
    !ns.is_empty() && ns.len() <= 64 && ns.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// The trio's iceoryx2 configuration: iceoryx2's defaults, rooted in the private runtime
/// directory ([`root::runtime_dir`], checked), with the per-uid segment prefix. No file is
/// read: `./config/iceoryx2.toml` and the user's and system's iceoryx2 files change nothing.
pub fn config() -> Result<Config, WireError> {
    let dir = root::runtime_dir()?;
    let mut config = Config::default();
    let bad = |message: &str| FileError::Io {
        path: dir.clone(),
        source: std::io::Error::other(message.to_owned()),
    };
    let mut path = dir.join("iceoryx2").to_string_lossy().into_owned();
    path.push('/');
    let root_path =
        Path::new(path.as_bytes()).map_err(|_| bad("too long or not a valid path for iceoryx2"))?;
    config.global.set_root_path(&root_path);
    config.global.prefix = FileName::new(root::shm_prefix().as_bytes())
        .map_err(|_| bad("the segment prefix is not a file name"))?;
    // iceoryx2 creates its directories inside ours; where they exist, they must be ours too.
    for sub in ["iceoryx2", "iceoryx2/services", "iceoryx2/nodes"] {
        let p = dir.join(sub);
        if std::fs::symlink_metadata(&p).is_ok() {
            safefile::check_private_dir(&p)?;
        }
    }
    Ok(config)
}

/// Removes the resources of dead nodes (crashed processes) of namespace `ns`. Returns how many
/// were cleaned.
pub fn cleanup_dead_nodes(ns: &str) -> usize {
    config().map_or(0, |c| cleanup_dead_nodes_in(&c, ns))
}

fn cleanup_dead_nodes_in(config: &Config, ns: &str) -> usize {
    let prefix = format!("{ns}/");
    let mut cleaned = 0;
    let _ = Node::<Ipc>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            let ours = view.details().as_ref().is_some_and(|d| d.name().as_str().starts_with(&prefix));
            if ours && view.try_remove_stale_resources().is_ok() {
                cleaned += 1;
            }
        }
        CallbackProgression::Continue
    });
    cleaned
}

/// A publish-subscribe service's settings, as the trio sets them: compared after opening.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PubSubSettings {
    publishers: usize,
    subscribers: usize,
    nodes: usize,
    buffer: usize,
    borrowed: usize,
    history: usize,
    safe_overflow: bool,
}

impl PubSubSettings {
    fn of(c: &iceoryx2::service::static_config::publish_subscribe::StaticConfig) -> Self {
        Self {
            publishers: c.max_publishers(),
            subscribers: c.max_subscribers(),
            nodes: c.max_nodes(),
            buffer: c.subscriber_max_buffer_size(),
            borrowed: c.subscriber_max_borrowed_samples(),
            history: c.history_size(),
            safe_overflow: c.has_safe_overflow(),
        }
    }
}

impl Channels {
    /// Opens (or creates) every service of namespace `ns` for `role`, after cleaning the dead
    /// nodes of that namespace.
    pub fn open(ns: &str, role: Role) -> Result<Self, WireError> {
        if !valid_namespace(ns) {
            return Err(WireError::BadNamespace(ns.to_owned()));
        }
        let config = config()?;
        // The defaults are intended; iceoryx2 would say so on every start.
        set_log_level(LogLevel::Error);
        cleanup_dead_nodes_in(&config, ns);
        let node_name = format!("{ns}/{}", role.name());
        let node = NodeBuilder::new()
            .name(&node_name.as_str().try_into().map_err(|_| WireError::BadNamespace(ns.to_owned()))?)
            .config(&config)
            // The loops handle SIGINT/SIGTERM themselves (see `realtime::signals`).
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|error| WireError::Node { name: node_name.clone(), error })?;
        let state = Self::pubsub::<StateV1>(&node, ns, "state")?;
        let command = Self::pubsub::<CommandV1>(&node, ns, "command")?;
        let telemetry = Self::pubsub::<TelemetryV2>(&node, ns, "telemetry")?;
        let estop = Self::pubsub_with::<EstopV1>(&node, ns, "estop", MAX_ESTOP_SENDERS, ESTOP_BUFFER)?;
        let estop_ack = Self::pubsub_with::<EstopAckV1>(&node, ns, "estop_ack", 1, ESTOP_BUFFER)?;
        let state_ready = Self::event(&node, ns, "state_ready")?;
        let command_ready = Self::event(&node, ns, "command_ready")?;
        let estop_ready = Self::event_with(&node, ns, "estop_ready", MAX_ESTOP_SENDERS)?;
        Ok(Self {
            ns: ns.to_owned(),
            node,
            state,
            command,
            telemetry,
            estop,
            estop_ack,
            state_ready,
            command_ready,
            estop_ready,
        })
    }

    /// Opens (or creates) channel `<ns>/<channel>` for payload `T` with the trio's limits and
    /// one publisher. A peer whose `T` has another type name or layout than the existing
    /// service's is refused with [`WireError::Incompatible`], which names the schema mismatch;
    /// a service with other limits, with [`WireError::Foreign`].
    pub fn pubsub<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        node: &Node<Ipc>,
        ns: &str,
        channel: &str,
    ) -> Result<publish_subscribe::PortFactory<Ipc, T, ()>, WireError> {
        Self::pubsub_with(node, ns, channel, 1, MAX_BUFFER)
    }

    fn pubsub_with<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        node: &Node<Ipc>,
        ns: &str,
        channel: &str,
        publishers: usize,
        buffer: usize,
    ) -> Result<publish_subscribe::PortFactory<Ipc, T, ()>, WireError> {
        let name = service_name(ns, channel)?;
        let expected = PubSubSettings {
            publishers,
            subscribers: MAX_SUBSCRIBERS,
            nodes: MAX_NODES,
            buffer,
            borrowed: 2,
            history: 0,
            safe_overflow: true,
        };
        let factory = node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .max_publishers(expected.publishers)
            .max_subscribers(expected.subscribers)
            .max_nodes(expected.nodes)
            .subscriber_max_buffer_size(expected.buffer)
            .subscriber_max_borrowed_samples(expected.borrowed)
            .history_size(expected.history)
            .enable_safe_overflow(expected.safe_overflow)
            .open_or_create()
            .map_err(|error| {
                use PublishSubscribeOpenError::*;
                let service = name.to_string();
                match error {
                    PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                        e @ (IncompatibleTypes
                        | IncompatibleMessagingPattern
                        | IncompatibleAttributes
                        | IncompatibleOverflowBehavior),
                    ) => WireError::Incompatible { service, error: e },
                    error => WireError::Service { service, error },
                }
            })?;
        let found = PubSubSettings::of(factory.static_config());
        if found != expected {
            return Err(WireError::Foreign {
                service: name.to_string(),
                found: format!("{found:?}"),
                expected: format!("{expected:?}"),
            });
        }
        Ok(factory)
    }

    fn event(node: &Node<Ipc>, ns: &str, channel: &str) -> Result<event::PortFactory<Ipc>, WireError> {
        Self::event_with(node, ns, channel, 2)
    }

    fn event_with(
        node: &Node<Ipc>,
        ns: &str,
        channel: &str,
        notifiers: usize,
    ) -> Result<event::PortFactory<Ipc>, WireError> {
        let name = service_name(ns, channel)?;
        let listeners = 2;
        let factory = node
            .service_builder(&name)
            .event()
            .max_notifiers(notifiers)
            .max_listeners(listeners)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|error| WireError::Event { service: name.to_string(), error })?;
        let c = factory.static_config();
        let found = (c.max_notifiers(), c.max_listeners(), c.max_nodes());
        if found != (notifiers, listeners, MAX_NODES) {
            return Err(WireError::Foreign {
                service: name.to_string(),
                found: format!("notifiers, listeners, nodes {found:?}"),
                expected: format!("{:?}", (notifiers, listeners, MAX_NODES)),
            });
        }
        Ok(factory)
    }

    /// The namespace.
    pub fn namespace(&self) -> &str {
        &self.ns
    }

    fn publisher<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        &self,
        factory: &publish_subscribe::PortFactory<Ipc, T, ()>,
        channel: &str,
        who: &'static str,
    ) -> Result<Publisher<Ipc, T, ()>, WireError> {
        let service = format!("{}/{channel}", self.ns);
        factory.publisher_builder().max_loaned_samples(1).create().map_err(|e| match e {
            PublisherCreateError::ExceedsMaxSupportedPublishers => {
                WireError::PublisherTaken { service, who, ns: self.ns.clone() }
            }
            error => WireError::Publisher { service, error },
        })
    }

    fn subscriber<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        &self,
        factory: &publish_subscribe::PortFactory<Ipc, T, ()>,
        channel: &str,
        buffer: usize,
    ) -> Result<Subscriber<Ipc, T, ()>, WireError> {
        factory
            .subscriber_builder()
            .buffer_size(buffer.clamp(1, factory.static_config().subscriber_max_buffer_size()))
            .create()
            .map_err(|error| WireError::Subscriber { service: format!("{}/{channel}", self.ns), error })
    }

    /// The state publisher (the plant's).
    pub fn state_publisher(&self) -> Result<Publisher<Ipc, StateV1, ()>, WireError> {
        self.publisher(&self.state, "state", "plant")
    }

    /// The command publisher (the controller's).
    pub fn command_publisher(&self) -> Result<Publisher<Ipc, CommandV1, ()>, WireError> {
        self.publisher(&self.command, "command", "controller")
    }

    /// The telemetry publisher (the controller's).
    pub fn telemetry_publisher(&self) -> Result<Publisher<Ipc, TelemetryV2, ()>, WireError> {
        self.publisher(&self.telemetry, "telemetry", "controller")
    }

    /// A state subscriber with a buffer of `buffer` samples.
    pub fn state_subscriber(&self, buffer: usize) -> Result<Subscriber<Ipc, StateV1, ()>, WireError> {
        self.subscriber(&self.state, "state", buffer)
    }

    /// A command subscriber.
    pub fn command_subscriber(&self, buffer: usize) -> Result<Subscriber<Ipc, CommandV1, ()>, WireError> {
        self.subscriber(&self.command, "command", buffer)
    }

    /// A telemetry subscriber.
    pub fn telemetry_subscriber(&self, buffer: usize) -> Result<Subscriber<Ipc, TelemetryV2, ()>, WireError> {
        self.subscriber(&self.telemetry, "telemetry", buffer)
    }

    /// An e-stop publisher (anyone's, up to [`MAX_ESTOP_SENDERS`] at once).
    pub fn estop_publisher(&self) -> Result<Publisher<Ipc, EstopV1, ()>, WireError> {
        self.publisher(&self.estop, "estop", "e-stop sender")
    }

    /// The e-stop subscriber (the plant's; the monitor's).
    pub fn estop_subscriber(&self, buffer: usize) -> Result<Subscriber<Ipc, EstopV1, ()>, WireError> {
        self.subscriber(&self.estop, "estop", buffer)
    }

    /// The e-stop acknowledgement publisher (the plant's).
    pub fn estop_ack_publisher(&self) -> Result<Publisher<Ipc, EstopAckV1, ()>, WireError> {
        self.publisher(&self.estop_ack, "estop_ack", "plant")
    }

    /// An e-stop acknowledgement subscriber.
    pub fn estop_ack_subscriber(&self, buffer: usize) -> Result<Subscriber<Ipc, EstopAckV1, ()>, WireError> {
        self.subscriber(&self.estop_ack, "estop_ack", buffer)
    }

    fn notifier(&self, f: &event::PortFactory<Ipc>, channel: &str) -> Result<Notifier<Ipc>, WireError> {
        f.notifier_builder()
            .create()
            .map_err(|error| WireError::Notifier { service: format!("{}/{channel}", self.ns), error })
    }

    fn listener(&self, f: &event::PortFactory<Ipc>, channel: &str) -> Result<Listener<Ipc>, WireError> {
        f.listener_builder()
            .create()
            .map_err(|error| WireError::Listener { service: format!("{}/{channel}", self.ns), error })
    }

    /// Notifier of "a new state is published" (the plant's, at every tick, in real time and
    /// in lockstep).
    pub fn state_ready_notifier(&self) -> Result<Notifier<Ipc>, WireError> {
        self.notifier(&self.state_ready, "state_ready")
    }

    /// Listener for "a new state is published": a state-woken controller's (`--wake state`,
    /// the default) and a lockstep controller's.
    pub fn state_ready_listener(&self) -> Result<Listener<Ipc>, WireError> {
        self.listener(&self.state_ready, "state_ready")
    }

    /// Lockstep: notifier of "a new command is published" (the controller's).
    pub fn command_ready_notifier(&self) -> Result<Notifier<Ipc>, WireError> {
        self.notifier(&self.command_ready, "command_ready")
    }

    /// "An e-stop request is published": a sender's notifier.
    pub fn estop_ready_notifier(&self) -> Result<Notifier<Ipc>, WireError> {
        self.notifier(&self.estop_ready, "estop_ready")
    }

    /// "An e-stop request is published": the plant's e-stop thread's listener.
    pub fn estop_ready_listener(&self) -> Result<Listener<Ipc>, WireError> {
        self.listener(&self.estop_ready, "estop_ready")
    }

    /// Lockstep: listener for "a new command is published" (the plant's).
    pub fn command_ready_listener(&self) -> Result<Listener<Ipc>, WireError> {
        self.listener(&self.command_ready, "command_ready")
    }
}
