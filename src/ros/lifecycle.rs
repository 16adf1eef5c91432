//! A managed node's lifecycle endpoints, as rclcpp_lifecycle offers them: `~/get_state`,
//! `~/change_state`, `~/get_available_states`, `~/get_available_transitions`,
//! `~/get_transition_graph` and `~/transition_event`. The states and transitions are
//! [`crate::lifecycle::Lifecycle`]'s; what a transition does is the node's callback.

use super::msg::lifecycle_msgs::{
    ChangeState, ChangeStateRequest, ChangeStateResponse, GetAvailableStates,
    GetAvailableStatesResponse, GetAvailableTransitions, GetAvailableTransitionsResponse, GetState,
    GetStateResponse, Transition as TransitionMsg, TransitionEvent,
};
use super::msg::RosServiceType;
use super::names::Names;
use super::{reliable, RosError};
use crate::lifecycle::{Lifecycle, State, Step, Transition};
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

impl LifecycleServers {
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
