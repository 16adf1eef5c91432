//! The ROS 2 managed-node life cycle without ROS: the primary states (unconfigured, inactive,
//! active, finalized), the transitions between them through their transition states, and the
//! ids and labels of `lifecycle_msgs/msg/State` and `Transition`, as rcl_lifecycle has them.
//! A node runs a transition's callback between [`Lifecycle::begin`] and [`Lifecycle::finish`];
//! each returns the [`Step`] to publish on `~/transition_event`.

/// A state: the four primary ones and the transition states between them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// Created, not configured (id 1).
    Unconfigured,
    /// Configured, not running (2).
    Inactive,
    /// Running (3).
    Active,
    /// Shut down (4).
    Finalized,
    /// Configuring (10).
    Configuring,
    /// Cleaning up (11).
    CleaningUp,
    /// Shutting down (12).
    ShuttingDown,
    /// Activating (13).
    Activating,
    /// Deactivating (14).
    Deactivating,
}

impl State {
    /// `lifecycle_msgs/msg/State` id.
    pub fn id(self) -> u8 {
        match self {
            State::Unconfigured => 1,
            State::Inactive => 2,
            State::Active => 3,
            State::Finalized => 4,
            State::Configuring => 10,
            State::CleaningUp => 11,
            State::ShuttingDown => 12,
            State::Activating => 13,
            State::Deactivating => 14,
        }
    }

    /// rcl_lifecycle's label.
    pub fn label(self) -> &'static str {
        match self {
            State::Unconfigured => "unconfigured",
            State::Inactive => "inactive",
            State::Active => "active",
            State::Finalized => "finalized",
            State::Configuring => "configuring",
            State::CleaningUp => "cleaningup",
            State::ShuttingDown => "shuttingdown",
            State::Activating => "activating",
            State::Deactivating => "deactivating",
        }
    }

    /// The states `get_available_states` lists.
    pub const ALL: [State; 9] = [
        State::Unconfigured,
        State::Inactive,
        State::Active,
        State::Finalized,
        State::Configuring,
        State::CleaningUp,
        State::ShuttingDown,
        State::Activating,
        State::Deactivating,
    ];
}

/// A transition a client can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    /// unconfigured → inactive (id 1).
    Configure,
    /// inactive → unconfigured (2).
    Cleanup,
    /// inactive → active (3).
    Activate,
    /// active → inactive (4).
    Deactivate,
    /// unconfigured → finalized (5).
    UnconfiguredShutdown,
    /// inactive → finalized (6).
    InactiveShutdown,
    /// active → finalized (7).
    ActiveShutdown,
}

impl Transition {
    const ALL: [Transition; 7] = [
        Transition::Configure,
        Transition::Cleanup,
        Transition::Activate,
        Transition::Deactivate,
        Transition::UnconfiguredShutdown,
        Transition::InactiveShutdown,
        Transition::ActiveShutdown,
    ];

    /// `lifecycle_msgs/msg/Transition` id.
    pub fn id(self) -> u8 {
        match self {
            Transition::Configure => 1,
            Transition::Cleanup => 2,
            Transition::Activate => 3,
            Transition::Deactivate => 4,
            Transition::UnconfiguredShutdown => 5,
            Transition::InactiveShutdown => 6,
            Transition::ActiveShutdown => 7,
        }
    }

    /// rcl_lifecycle's label (the three shutdowns are all `shutdown`).
    pub fn label(self) -> &'static str {
        match self {
            Transition::Configure => "configure",
            Transition::Cleanup => "cleanup",
            Transition::Activate => "activate",
            Transition::Deactivate => "deactivate",
            _ => "shutdown",
        }
    }

    /// The primary state it starts from.
    pub fn start(self) -> State {
        match self {
            Transition::Configure | Transition::UnconfiguredShutdown => State::Unconfigured,
            Transition::Cleanup | Transition::Activate | Transition::InactiveShutdown => {
                State::Inactive
            }
            Transition::Deactivate | Transition::ActiveShutdown => State::Active,
        }
    }

    /// The transition state it passes through.
    pub fn via(self) -> State {
        match self {
            Transition::Configure => State::Configuring,
            Transition::Cleanup => State::CleaningUp,
            Transition::Activate => State::Activating,
            Transition::Deactivate => State::Deactivating,
            _ => State::ShuttingDown,
        }
    }

    /// Where it ends when its callback succeeds.
    pub fn goal(self) -> State {
        match self {
            Transition::Configure | Transition::Deactivate => State::Inactive,
            Transition::Cleanup => State::Unconfigured,
            Transition::Activate => State::Active,
            _ => State::Finalized,
        }
    }

    /// The id of the second step: `TRANSITION_ON_<X>_SUCCESS` or `_FAILURE`.
    fn on_result_id(self, ok: bool) -> u8 {
        let base = match self {
            Transition::Configure => 10,
            Transition::Cleanup => 20,
            Transition::Activate => 30,
            Transition::Deactivate => 40,
            _ => 50,
        };
        if ok {
            base
        } else {
            base + 1
        }
    }
}

/// One step of a transition, as `~/transition_event` carries it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Step {
    /// The transition's id (1-7, or the `on_*` result id).
    pub id: u8,
    /// Its label.
    pub label: &'static str,
    /// Where it started.
    pub start: State,
    /// Where it went.
    pub goal: State,
}

/// Why a transition is not taken.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum LifecycleError {
    /// No transition has that id or label.
    #[error("no transition has id {id} and label '{label}'")]
    Unknown {
        /// The id asked for.
        id: u8,
        /// The label asked for.
        label: String,
    },
    /// The transition does not start from the current state.
    #[error("transition '{transition}' is not available in state '{state}'")]
    NotAvailable {
        /// Its label.
        transition: &'static str,
        /// The current state's label.
        state: &'static str,
    },
    /// A transition is under way.
    #[error("transition '{0}' is under way")]
    Busy(&'static str),
}

/// A node's place in the life cycle.
#[derive(Debug, Clone)]
pub struct Lifecycle {
    state: State,
    under_way: Option<Transition>,
}

impl Default for Lifecycle {
    fn default() -> Self {
        Lifecycle {
            state: State::Unconfigured,
            under_way: None,
        }
    }
}

impl Lifecycle {
    /// The current state (a transition state while a callback runs).
    pub fn state(&self) -> State {
        self.state
    }

    /// The transitions available now.
    pub fn available(&self) -> Vec<Transition> {
        match self.under_way {
            Some(_) => Vec::new(),
            None => Transition::ALL
                .into_iter()
                .filter(|t| t.start() == self.state)
                .collect(),
        }
    }

    /// Every transition (`get_transition_graph`).
    pub fn graph() -> [Transition; 7] {
        Transition::ALL
    }

    /// The transition a ChangeState request names: by `id`, or by `label` when `id` is 0
    /// (`shutdown` is the one from the current state).
    pub fn requested(&self, id: u8, label: &str) -> Result<Transition, LifecycleError> {
        let unknown = || LifecycleError::Unknown {
            id,
            label: label.into(),
        };
        match id {
            0 => Transition::ALL
                .into_iter()
                .filter(|t| t.label() == label)
                .find(|t| t.label() != "shutdown" || t.start() == self.state)
                .or_else(|| Transition::ALL.into_iter().find(|t| t.label() == label))
                .ok_or_else(unknown),
            _ => Transition::ALL
                .into_iter()
                .find(|t| t.id() == id)
                .ok_or_else(unknown),
        }
    }

    /// Starts `t`: into its transition state; then run its callback and [`finish`](Self::finish).
    pub fn begin(&mut self, t: Transition) -> Result<Step, LifecycleError> {
        if let Some(u) = self.under_way {
            return Err(LifecycleError::Busy(u.label()));
        }
        if t.start() != self.state {
            return Err(LifecycleError::NotAvailable {
                transition: t.label(),
                state: self.state.label(),
            });
        }
        self.under_way = Some(t);
        self.state = t.via();
        Ok(Step {
            id: t.id(),
            label: t.label(),
            start: t.start(),
            goal: t.via(),
        })
    }

    /// Ends the transition under way: to its goal if its callback succeeded (`ok`), else back
    /// to where it started. `None` if none is under way.
    pub fn finish(&mut self, ok: bool) -> Option<Step> {
        let t = self.under_way.take()?;
        let to = if ok { t.goal() } else { t.start() };
        self.state = to;
        Some(Step {
            id: t.on_result_id(ok),
            label: t.label(),
            start: t.via(),
            goal: to,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_primary_states_follow_rcl_lifecycle() {
        let mut l = Lifecycle::default();
        assert_eq!(l.state(), State::Unconfigured);
        assert_eq!(
            l.available(),
            [Transition::Configure, Transition::UnconfiguredShutdown]
        );
        let e = l.begin(Transition::Activate).unwrap_err();
        assert_eq!(
            e.to_string(),
            "transition 'activate' is not available in state 'unconfigured'"
        );
        let s = l.begin(Transition::Configure).unwrap();
        assert_eq!(
            (s.id, s.start, s.goal),
            (1, State::Unconfigured, State::Configuring)
        );
        assert!(l.available().is_empty());
        assert!(matches!(
            l.begin(Transition::Configure),
            Err(LifecycleError::Busy(_))
        ));
        // A failed callback goes back.
        let s = l.finish(false).unwrap();
        assert_eq!((s.id, s.goal), (11, State::Unconfigured));
        l.begin(Transition::Configure).unwrap();
        assert_eq!(l.finish(true).unwrap().id, 10);
        assert_eq!(l.state(), State::Inactive);
        l.begin(Transition::Activate).unwrap();
        l.finish(true);
        assert_eq!(l.state(), State::Active);
        assert_eq!(
            l.available(),
            [Transition::Deactivate, Transition::ActiveShutdown]
        );
        // By label: "shutdown" is the one from the current state.
        let t = l.requested(0, "shutdown").unwrap();
        assert_eq!(t, Transition::ActiveShutdown);
        assert_eq!(l.requested(4, "").unwrap(), Transition::Deactivate);
        assert!(l.requested(0, "explode").is_err());
        assert!(l.requested(9, "").is_err());
        l.begin(t).unwrap();
        let s = l.finish(true).unwrap();
        assert_eq!(
            (s.id, s.start, s.goal),
            (50, State::ShuttingDown, State::Finalized)
        );
        assert!(l.available().is_empty());
        assert_eq!(State::ALL.map(State::id), [1, 2, 3, 4, 10, 11, 12, 13, 14]);
    }
}
