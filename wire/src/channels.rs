//! The services of one trio, under a namespace, opened with explicit limits.
//!
//! Channels (publish-subscribe): `<ns>/state` (plant to all), `<ns>/command` (controller to
//! plant), `<ns>/telemetry` (controller to monitor). Events, used only in lockstep mode where
//! a process must sleep until data arrives: `<ns>/state_ready` and `<ns>/command_ready`.
//!
//! Every channel takes one publisher. Subscribers get a buffer of their own choosing up to
//! [`MAX_BUFFER`]; publishers overwrite the oldest sample of a full buffer (safe overflow), so
//! a stalled monitor loses samples (and counts the gaps) but never blocks the loop.

use crate::payload::{CommandV1, StateV1, TelemetryV2};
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

/// Largest subscriber buffer a channel offers (samples).
pub const MAX_BUFFER: usize = 4096;
/// Most subscribers per channel (monitor, controller, tests, a spare).
pub const MAX_SUBSCRIBERS: usize = 4;
/// Most nodes on one channel.
pub const MAX_NODES: usize = 8;

/// The zero-copy service type of the trio (inter-process).
pub type Ipc = ipc::Service;

/// Who is opening the channels (names the node `<ns>/<role>`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The plant emulator.
    Plant,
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
    /// The node could not be created.
    #[error("creating the iceoryx2 node `{name}`: {error:?}{hint}")]
    Node {
        /// Node name.
        name: String,
        /// iceoryx2's error.
        error: NodeCreationFailure,
        /// Why, when it can be told (another user's resources).
        hint: String,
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
    state_ready: event::PortFactory<Ipc>,
    command_ready: event::PortFactory<Ipc>,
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

/// Says so when iceoryx2's files belong to another user: only their owner may open the
/// channels (iceoryx2 creates them owner-only), which is what keeps other users from writing
/// commands to the robot.
fn owner_hint() -> String {
    use std::os::unix::fs::MetadataExt;
    let root = Config::global_config().global.root_path().to_string();
    match std::fs::metadata(&root) {
        // SAFETY: geteuid has no preconditions.
        Ok(m) if m.uid() != unsafe { libc_geteuid() } => format!(
            " (the iceoryx2 resources in {root} belong to uid {}, and only their owner may open them; \
             run as that user)",
            m.uid()
        ),
        _ => String::new(),
    }
}

unsafe extern "C" {
    #[link_name = "geteuid"]
    fn libc_geteuid() -> u32;
}

/// Removes the resources of dead nodes (crashed processes) of namespace `ns`. Returns how many
/// were cleaned.
pub fn cleanup_dead_nodes(ns: &str) -> usize {
    let prefix = format!("{ns}/");
    let mut cleaned = 0;
    let _ = Node::<Ipc>::list(Config::global_config(), |state| {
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

impl Channels {
    /// Opens (or creates) every service of namespace `ns` for `role`, after cleaning the dead
    /// nodes of that namespace.
    pub fn open(ns: &str, role: Role) -> Result<Self, WireError> {
        if !valid_namespace(ns) {
            return Err(WireError::BadNamespace(ns.to_owned()));
        }
        // iceoryx2 warns on every start that no config file exists; the defaults are intended.
        set_log_level(LogLevel::Error);
        cleanup_dead_nodes(ns);
        let node_name = format!("{ns}/{}", role.name());
        let node = NodeBuilder::new()
            .name(&node_name.as_str().try_into().map_err(|_| WireError::BadNamespace(ns.to_owned()))?)
            // The loops handle SIGINT/SIGTERM themselves (see `realtime::signals`).
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|error| WireError::Node { name: node_name.clone(), error, hint: owner_hint() })?;
        let state = Self::pubsub::<StateV1>(&node, ns, "state")?;
        let command = Self::pubsub::<CommandV1>(&node, ns, "command")?;
        let telemetry = Self::pubsub::<TelemetryV2>(&node, ns, "telemetry")?;
        let state_ready = Self::event(&node, ns, "state_ready")?;
        let command_ready = Self::event(&node, ns, "command_ready")?;
        Ok(Self { ns: ns.to_owned(), node, state, command, telemetry, state_ready, command_ready })
    }

    /// Opens (or creates) channel `<ns>/<channel>` for payload `T` with the trio's limits.
    /// A peer whose `T` has another type name or layout than the existing service's is refused
    /// with [`WireError::Incompatible`], which names the schema mismatch.
    pub fn pubsub<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        node: &Node<Ipc>,
        ns: &str,
        channel: &str,
    ) -> Result<publish_subscribe::PortFactory<Ipc, T, ()>, WireError> {
        let name = service_name(ns, channel)?;
        node.service_builder(&name)
            .publish_subscribe::<T>()
            .max_publishers(1)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .subscriber_max_buffer_size(MAX_BUFFER)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(true)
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
            })
    }

    fn event(node: &Node<Ipc>, ns: &str, channel: &str) -> Result<event::PortFactory<Ipc>, WireError> {
        let name = service_name(ns, channel)?;
        node.service_builder(&name)
            .event()
            .max_notifiers(2)
            .max_listeners(2)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|error| WireError::Event { service: name.to_string(), error })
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
            .buffer_size(buffer.clamp(1, MAX_BUFFER))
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

    /// Lockstep: notifier of "a new state is published" (the plant's).
    pub fn state_ready_notifier(&self) -> Result<Notifier<Ipc>, WireError> {
        self.notifier(&self.state_ready, "state_ready")
    }

    /// Lockstep: listener for "a new state is published" (the controller's).
    pub fn state_ready_listener(&self) -> Result<Listener<Ipc>, WireError> {
        self.listener(&self.state_ready, "state_ready")
    }

    /// Lockstep: notifier of "a new command is published" (the controller's).
    pub fn command_ready_notifier(&self) -> Result<Notifier<Ipc>, WireError> {
        self.notifier(&self.command_ready, "command_ready")
    }

    /// Lockstep: listener for "a new command is published" (the plant's).
    pub fn command_ready_listener(&self) -> Result<Listener<Ipc>, WireError> {
        self.listener(&self.command_ready, "command_ready")
    }
}
