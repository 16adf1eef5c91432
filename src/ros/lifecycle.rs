//! A managed node's lifecycle endpoints, as rclcpp_lifecycle offers them: `~/get_state`,
//! `~/change_state`, `~/get_available_states`, `~/get_available_transitions`,
//! `~/get_transition_graph` and `~/transition_event`. The states and transitions are
//! [`crate::lifecycle::Lifecycle`]'s; what a transition does is the node's callback.

use super::action::RmwRequestId;
use super::msg::lifecycle_msgs::{
    ChangeState, ChangeStateRequest, ChangeStateResponse, GetAvailableStates,
    GetAvailableStatesResponse, GetAvailableTransitions, GetAvailableTransitionsResponse, GetState,
    GetStateResponse, Transition as TransitionMsg, TransitionEvent,
};
use super::msg::RosServiceType;
use super::names::Names;
use super::{reliable, RosError};
use crate::lifecycle::{Lifecycle, State, Step, Transition};
use futures::stream::{self, Stream, StreamExt};
use ros2_client::{Node, Publisher, Server, ServiceMapping};

type ServerOf<S> = Server<<S as RosServiceType>::Request, <S as RosServiceType>::Response>;

/// The lifecycle services' servers (their request streams are read by the node's loop).
pub struct LifecycleServers {
    /// `~/change_state`.
    pub change_state: ServerOf<ChangeState>,
    /// `~/get_state`.
    pub get_state: ServerOf<GetState>,
    /// `~/get_available_states`.
    pub get_available_states: ServerOf<GetAvailableStates>,
    /// `~/get_available_transitions`.
    pub get_available_transitions: ServerOf<GetAvailableTransitions>,
    /// `~/get_transition_graph`.
    pub get_transition_graph: ServerOf<GetAvailableTransitions>,
}

fn server<S: RosServiceType>(
    node: &mut Node,
    names: &Names,
    name: &str,
) -> Result<ServerOf<S>, RosError> {
    node.create_server(
        ServiceMapping::Enhanced,
        &names.resolve(&format!("~/{name}"))?,
        &S::type_name(),
        reliable(10),
        reliable(10),
    )
    .map_err(RosError::dds(format!("service ~/{name}")))
}

/// A request to one of the five services.
pub enum LifecycleRequest {
    /// `~/change_state`.
    Change(RmwRequestId, ChangeStateRequest),
    /// `~/get_state`.
    State(RmwRequestId),
    /// `~/get_available_states`.
    States(RmwRequestId),
    /// `~/get_available_transitions`.
    Transitions(RmwRequestId),
    /// `~/get_transition_graph`.
    Graph(RmwRequestId),
}

/// A node with a life cycle: its transitions, and the `~/change_state` handling every such
/// node shares.
pub trait Managed {
    /// Its lifecycle state.
    fn managed(&self) -> &ManagedNode;
    /// Runs transition `t` (the node's callbacks); the reason if it failed.
    fn transition(&mut self, t: Transition) -> Result<(), String>;
    /// Logs a refused change.
    fn refused(&self, msg: &str);

    /// Parameter `autostart`: configure, then activate; an error names the step that failed.
    fn autostart(&mut self) -> Result<(), RosError> {
        for t in [Transition::Configure, Transition::Activate] {
            self.transition(t).map_err(|e| {
                RosError::setting(
                    "parameter autostart",
                    true,
                    format!("{} failed: {e}", t.label()),
                )
            })?;
        }
        Ok(())
    }

    /// A `~/change_state` request: the transition it names, run.
    fn on_change_state(&mut self, req: &ChangeStateRequest) -> ChangeStateResponse {
        let r = self
            .managed()
            .requested(req)
            .and_then(|t| self.transition(t));
        if let Err(e) = &r {
            self.refused(&format!("change_state refused: {e}"));
        }
        ManagedNode::change_response(&r)
    }

    /// Answers `req` (`~/change_state` through [`on_change_state`](Self::on_change_state)).
    fn on_lifecycle(&mut self, servers: &LifecycleServers, req: LifecycleRequest) {
        let sent = |what: &str, r: Result<(), _>| super::sent(what, r);
        let m = self.managed();
        match req {
            LifecycleRequest::State(q) => sent(
                "~/get_state",
                servers.get_state.send_response(q, m.get_state()),
            ),
            LifecycleRequest::States(q) => sent(
                "~/get_available_states",
                servers
                    .get_available_states
                    .send_response(q, m.get_available_states()),
            ),
            LifecycleRequest::Transitions(q) => sent(
                "~/get_available_transitions",
                servers
                    .get_available_transitions
                    .send_response(q, m.get_transitions(false)),
            ),
            LifecycleRequest::Graph(q) => sent(
                "~/get_transition_graph",
                servers
                    .get_transition_graph
                    .send_response(q, m.get_transitions(true)),
            ),
            LifecycleRequest::Change(q, req) => {
                let resp = self.on_change_state(&req);
                sent(
                    "~/change_state",
                    servers.change_state.send_response(q, resp),
                );
            }
        }
    }
}

impl LifecycleServers {
    /// The five services' requests as one stream (a read error is logged and skipped).
    pub fn requests(&self) -> impl Stream<Item = LifecycleRequest> + '_ {
        fn ok<T>(
            what: &'static str,
        ) -> impl FnMut(ros2_client::ReadResult<T>) -> futures::future::Ready<Option<T>> {
            move |r| {
                if let Err(e) = &r {
                    log::warn!("{what}: {e:?}");
                }
                futures::future::ready(r.ok())
            }
        }
        stream::select_all([
            self.change_state
                .receive_request_stream()
                .filter_map(ok("~/change_state"))
                .map(|(q, r)| LifecycleRequest::Change(q, r))
                .boxed(),
            self.get_state
                .receive_request_stream()
                .filter_map(ok("~/get_state"))
                .map(|(q, _)| LifecycleRequest::State(q))
                .boxed(),
            self.get_available_states
                .receive_request_stream()
                .filter_map(ok("~/get_available_states"))
                .map(|(q, _)| LifecycleRequest::States(q))
                .boxed(),
            self.get_available_transitions
                .receive_request_stream()
                .filter_map(ok("~/get_available_transitions"))
                .map(|(q, _)| LifecycleRequest::Transitions(q))
                .boxed(),
            self.get_transition_graph
                .receive_request_stream()
                .filter_map(ok("~/get_transition_graph"))
                .map(|(q, _)| LifecycleRequest::Graph(q))
                .boxed(),
        ])
    }

    /// The five services of a node.
    pub fn new(node: &mut Node, names: &Names) -> Result<Self, RosError> {
        Ok(LifecycleServers {
            change_state: server::<ChangeState>(node, names, "change_state")?,
            get_state: server::<GetState>(node, names, "get_state")?,
            get_available_states: server::<GetAvailableStates>(
                node,
                names,
                "get_available_states",
            )?,
            get_available_transitions: server::<GetAvailableTransitions>(
                node,
                names,
                "get_available_transitions",
            )?,
            get_transition_graph: server::<GetAvailableTransitions>(
                node,
                names,
                "get_transition_graph",
            )?,
        })
    }
}

/// A node's lifecycle: its state and `~/transition_event`.
pub struct ManagedNode {
    lifecycle: Lifecycle,
    events: Publisher<TransitionEvent>,
}

impl ManagedNode {
    /// Unconfigured, with `~/transition_event` on `node`.
    pub fn new(node: &mut Node, names: &Names) -> Result<Self, RosError> {
        Ok(ManagedNode {
            lifecycle: Lifecycle::default(),
            events: super::publisher(node, &names.resolve("~/transition_event")?, reliable(10))?,
        })
    }

    /// The current state.
    pub fn state(&self) -> State {
        self.lifecycle.state()
    }

    fn publish(&self, step: &Step) {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let event = TransitionEvent {
            timestamp: now,
            transition: TransitionMsg {
                id: step.id,
                label: step.label.into(),
            },
            start_state: step.start.into(),
            goal_state: step.goal.into(),
        };
        if let Err(e) = self.events.publish(event) {
            log::warn!("~/transition_event not sent: {e}");
        }
    }

    /// Runs transition `t` with the node's `callback` (its `Err` is the reason it failed,
    /// logged by the caller); whether it succeeded.
    pub fn run(
        &mut self,
        t: Transition,
        callback: impl FnOnce(Transition) -> Result<(), String>,
    ) -> Result<(), String> {
        let step = self.lifecycle.begin(t).map_err(|e| e.to_string())?;
        self.publish(&step);
        let r = callback(t);
        if let Some(step) = self.lifecycle.finish(r.is_ok()) {
            self.publish(&step);
        }
        r
    }

    /// A ChangeState request: the transition it names, or why none.
    pub fn requested(&self, req: &ChangeStateRequest) -> Result<Transition, String> {
        self.lifecycle
            .requested(req.transition.id, &req.transition.label)
            .map_err(|e| e.to_string())
    }

    /// The answer to `~/get_state`.
    pub fn get_state(&self) -> GetStateResponse {
        GetStateResponse {
            current_state: self.state().into(),
        }
    }

    /// The answer to `~/get_available_states`.
    pub fn get_available_states(&self) -> GetAvailableStatesResponse {
        GetAvailableStatesResponse {
            available_states: State::ALL.into_iter().map(Into::into).collect(),
        }
    }

    /// The answer to `~/get_available_transitions` (`graph`: every transition, for
    /// `~/get_transition_graph`).
    pub fn get_transitions(&self, graph: bool) -> GetAvailableTransitionsResponse {
        let ts = match graph {
            true => Lifecycle::graph().to_vec(),
            false => self.lifecycle.available(),
        };
        GetAvailableTransitionsResponse {
            available_transitions: ts.into_iter().map(Into::into).collect(),
        }
    }

    /// The answer to `~/change_state`.
    pub fn change_response(r: &Result<(), String>) -> ChangeStateResponse {
        ChangeStateResponse { success: r.is_ok() }
    }
}
