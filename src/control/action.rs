//! The `navigate_to_pose` action without ROS: the goal handles of a ROS 2 action server (their
//! status, result and the result requests waiting for it, the cancel policy of
//! `action_msgs/srv/CancelGoal`), Nav2's result codes, and the feedback's estimates.
//!
//! The navigator drives one goal at a time ([`Navigator`](super::navigator::Navigator)); an
//! action goal is a navigator goal with an id. It is *proposed* while it is planned (the
//! SendGoal request is answered only then, so that a goal the world cannot certify is
//! rejected, not accepted and aborted), *executing* while it is driven, and ends with the
//! navigator goal ([`GoalEnd`]).

use super::navigator::{Failure, GoalEnd};
use crate::State;

/// `action_msgs/msg/GoalStatus`'s status values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Not a goal this server knows (the answer to a result request for an unknown goal).
    Unknown = 0,
    /// Accepted, not yet executing.
    Accepted = 1,
    /// Being driven.
    Executing = 2,
    /// A cancel was accepted; not yet ended.
    Canceling = 3,
    /// Reached.
    Succeeded = 4,
    /// Canceled.
    Canceled = 5,
    /// Given up, or preempted by a newer goal.
    Aborted = 6,
}

impl Status {
    /// Whether the goal has ended.
    pub fn is_terminal(self) -> bool {
        matches!(self, Status::Succeeded | Status::Canceled | Status::Aborted)
    }
}

/// `nav2_msgs/action/NavigateToPose` result codes (Kilted).
pub mod error_code {
    /// Success, cancel and preemption.
    pub const NONE: u16 = 0;
    /// A failure the other codes do not name (no progress).
    pub const UNKNOWN: u16 = 9000;
    /// Nav2's behaviour tree could not be loaded (navfield has none; never sent).
    pub const FAILED_TO_LOAD_BEHAVIOR_TREE: u16 = 9001;
    /// No pose through TF longer than `failure_tolerance`.
    pub const TF_ERROR: u16 = 9002;
    /// Odometry stale longer than `failure_tolerance`.
    pub const TIMEOUT: u16 = 9003;
}

/// A goal's end as the action reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// A terminal status, or [`Status::Unknown`] for a goal this server does not know.
    pub status: Status,
    /// One of [`error_code`].
    pub error_code: u16,
    /// What happened, for a person; empty on success.
    pub error_msg: String,
}

impl Outcome {
    /// The outcome of a navigator goal that ended with `end`: a preempted goal is aborted
    /// with code NONE, as Nav2's navigators abort a goal a newer one preempts.
    pub fn of(end: &GoalEnd) -> Self {
        let (status, error_code, error_msg) = match end {
            GoalEnd::Succeeded => (Status::Succeeded, error_code::NONE, String::new()),
            GoalEnd::Canceled => (Status::Canceled, error_code::NONE, "canceled".into()),
            GoalEnd::Preempted => (
                Status::Aborted,
                error_code::NONE,
                "preempted by a newer goal".into(),
            ),
            GoalEnd::Refused(r) => (Status::Aborted, error_code::UNKNOWN, r.to_string()),
            GoalEnd::Aborted(f) => {
                let code = match f {
                    Failure::OdomStale { .. } => error_code::TIMEOUT,
                    Failure::Transform { .. } => error_code::TF_ERROR,
                    _ => error_code::UNKNOWN,
                };
                (Status::Aborted, code, f.to_string())
            }
        };
        Outcome {
            status,
            error_code,
            error_msg,
        }
    }

    /// The answer to a result request for a goal this server does not know.
    pub fn unknown_goal() -> Self {
        Outcome {
            status: Status::Unknown,
            error_code: error_code::UNKNOWN,
            error_msg: "unknown goal".into(),
        }
    }
}

/// Ended goals whose results are kept for late result requests.
pub const KEPT_ENDED: usize = 16;

#[derive(Debug, Clone)]
struct Handle<I, Q> {
    id: I,
    seq: u64,
    /// When it was accepted, s (the status list's stamp).
    accepted: f64,
    status: Status,
    outcome: Option<Outcome>,
    /// Result requests waiting for its end.
    waiting: Vec<Q>,
}

/// The goal handles of one action server: goal ids `I` (a UUID), request ids `Q`.
#[derive(Debug, Clone)]
pub struct Goals<I, Q> {
    /// Proposed goals being planned: their id, navigator goal number and SendGoal request.
    proposed: Vec<(I, u64, Q)>,
    /// Accepted goals, oldest first; at most [`KEPT_ENDED`] of them ended.
    handles: Vec<Handle<I, Q>>,
}

impl<I, Q> Default for Goals<I, Q> {
    fn default() -> Self {
        Goals {
            proposed: Vec::new(),
            handles: Vec::new(),
        }
    }
}

impl<I: Copy + PartialEq, Q> Goals<I, Q> {
    /// A SendGoal request `q` for goal `id`, planned as navigator goal `seq`.
    pub fn propose(&mut self, id: I, seq: u64, q: Q) {
        self.proposed.push((id, seq, q));
    }

    /// Navigator goal `seq` is planned: its SendGoal request is to be answered "accepted", and
    /// the goal executes from `stamp`. `None` if `seq` was not proposed.
    pub fn accept(&mut self, seq: u64, stamp: f64) -> Option<(I, Q)> {
        let k = self.proposed.iter().position(|p| p.1 == seq)?;
        let (id, seq, q) = self.proposed.remove(k);
        self.handles.push(Handle {
            id,
            seq,
            accepted: stamp,
            status: Status::Executing,
            outcome: None,
            waiting: Vec::new(),
        });
        Some((id, q))
    }

    /// The SendGoal request of proposed goal `seq`, to be answered "rejected", if there is one.
    pub fn reject(&mut self, seq: u64) -> Option<(I, Q)> {
        let k = self.proposed.iter().position(|p| p.1 == seq)?;
        let (id, _, q) = self.proposed.remove(k);
        Some((id, q))
    }

    /// The executing goal driven as navigator goal `seq`, if any.
    pub fn executing(&self, seq: u64) -> Option<I> {
        self.handles
            .iter()
            .find(|h| h.seq == seq && !h.status.is_terminal())
            .map(|h| h.id)
    }

    /// When goal `id` was accepted, s.
    pub fn accepted(&self, id: I) -> Option<f64> {
        self.handle(id).map(|h| h.accepted)
    }

    fn handle(&self, id: I) -> Option<&Handle<I, Q>> {
        self.handles.iter().find(|h| h.id == id)
    }

    /// Navigator goal `seq` ended with `outcome`: its id and the result requests to answer
    /// now (`None` if it is not an action goal, or has ended already).
    pub fn end(&mut self, seq: u64, outcome: Outcome) -> Option<(I, Vec<Q>, Outcome)> {
        let h = self
            .handles
            .iter_mut()
            .find(|h| h.seq == seq && !h.status.is_terminal())?;
        h.status = outcome.status;
        h.outcome = Some(outcome.clone());
        let out = (h.id, std::mem::take(&mut h.waiting), outcome);
        let ended = self
            .handles
            .iter()
            .filter(|h| h.status.is_terminal())
            .count();
        if ended > KEPT_ENDED {
            let k = self
                .handles
                .iter()
                .position(|h| h.status.is_terminal())
                .expect("counted");
            self.handles.remove(k);
        }
        Some(out)
    }

    /// A result request `q` for goal `id`: the answer now if the goal has ended (or is unknown),
    /// else `None` and the request waits for [`end`](Self::end).
    pub fn result_requested(&mut self, id: I, q: Q) -> Option<(Q, Outcome)> {
        match self.handles.iter_mut().find(|h| h.id == id) {
            Some(h) => match &h.outcome {
                Some(o) => Some((q, o.clone())),
                None => {
                    h.waiting.push(q);
                    None
                }
            },
            None => Some((q, Outcome::unknown_goal())),
        }
    }

    /// The goals a CancelGoal request for `id` (`None`: the zero id) and `stamp` (0: none)
    /// cancels, with their stamps: all (zero id, zero stamp), those accepted at or before
    /// `stamp` (zero id), `id` alone (zero stamp), or `id` and those at or before `stamp`;
    /// only goals that have not ended. They are marked canceling.
    pub fn cancel(&mut self, id: Option<I>, stamp: f64) -> Vec<(I, f64)> {
        let picks = |h: &Handle<I, Q>| match id {
            None if stamp == 0.0 => true,
            None => h.accepted <= stamp,
            Some(id) => h.id == id || (stamp != 0.0 && h.accepted <= stamp),
        };
        let mut out = Vec::new();
        for h in self.handles.iter_mut() {
            if !h.status.is_terminal() && picks(h) {
                h.status = Status::Canceling;
                out.push((h.id, h.accepted));
            }
        }
        out
    }

    /// Whether goal `id` is known and has ended (for the cancel response's return code).
    pub fn has_ended(&self, id: I) -> bool {
        self.handle(id).is_some_and(|h| h.status.is_terminal())
    }

    /// Whether goal `id` is known.
    pub fn knows(&self, id: I) -> bool {
        self.handle(id).is_some()
    }

    /// The status list (`action_msgs/msg/GoalStatusArray`): id, acceptance stamp, status.
    pub fn statuses(&self) -> impl Iterator<Item = (I, f64, Status)> + '_ {
        self.handles.iter().map(|h| (h.id, h.accepted, h.status))
    }
}

/// The feedback's estimates of what is left, from the predicted closed loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// The length of the predicted path, m.
    pub distance: f64,
    /// Its duration, s (the horizon if it does not arrive within it: a lower bound).
    pub time: f64,
}

impl Prediction {
    /// Of a path sampled every 1/`rate` s.
    pub fn of_path(path: &[State], rate: f64) -> Self {
        let distance = path
            .windows(2)
            .map(|w| ((w[1].x - w[0].x).powi(2) + (w[1].y - w[0].y).powi(2)).sqrt())
            .sum();
        Prediction {
            distance,
            time: path.len().saturating_sub(1) as f64 / rate,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::navigator::GoalRefused;

    #[test]
    fn a_goal_is_proposed_accepted_or_rejected_then_ends_once_and_answers_its_result_requests() {
        let mut g: Goals<u8, &str> = Goals::default();
        g.propose(1, 10, "send 1");
        g.propose(2, 11, "send 2");
        assert_eq!(g.reject(11), Some((2, "send 2")));
        assert_eq!(g.reject(11), None);
        assert_eq!(g.accept(10, 5.0), Some((1, "send 1")));
        assert_eq!(g.accept(10, 5.0), None);
        assert_eq!(g.executing(10), Some(1));
        // A result request before the end waits; an unknown goal is answered at once.
        assert_eq!(g.result_requested(1, "res a"), None);
        assert_eq!(g.result_requested(1, "res b"), None);
        let (q, o) = g.result_requested(9, "res 9").unwrap();
        assert_eq!((q, o.status), ("res 9", Status::Unknown));
        let (id, waiting, o) = g.end(10, Outcome::of(&GoalEnd::Succeeded)).unwrap();
        assert_eq!(
            (id, waiting, o.status, o.error_code),
            (1, vec!["res a", "res b"], Status::Succeeded, 0)
        );
        assert!(
            g.end(10, Outcome::of(&GoalEnd::Canceled)).is_none(),
            "ends once"
        );
        assert_eq!(g.executing(10), None);
        // A late request gets the kept result.
        let (_, o) = g.result_requested(1, "late").unwrap();
        assert_eq!(o.status, Status::Succeeded);
        assert_eq!(
            g.statuses().collect::<Vec<_>>(),
            [(1, 5.0, Status::Succeeded)]
        );
    }

    #[test]
    fn cancel_follows_the_cancel_goal_policy() {
        let mut g: Goals<u8, ()> = Goals::default();
        for (id, t) in [(1u8, 1.0), (2, 2.0), (3, 3.0)] {
            g.propose(id, id as u64, ());
            g.accept(id as u64, t);
        }
        g.end(3, Outcome::of(&GoalEnd::Preempted));
        // Ended goals are never canceled.
        assert_eq!(g.clone().cancel(None, 0.0), [(1, 1.0), (2, 2.0)]);
        assert_eq!(g.clone().cancel(None, 1.5), [(1, 1.0)]);
        assert_eq!(g.clone().cancel(Some(2), 0.0), [(2, 2.0)]);
        assert_eq!(g.clone().cancel(Some(2), 1.0), [(1, 1.0), (2, 2.0)]);
        assert!(g.clone().cancel(Some(3), 0.0).is_empty());
        assert!(g.has_ended(3) && !g.has_ended(1) && !g.knows(7));
        g.cancel(Some(1), 0.0);
        assert_eq!(g.statuses().next(), Some((1, 1.0, Status::Canceling)));
    }

    #[test]
    fn ended_goals_are_kept_up_to_a_bound() {
        let mut g: Goals<u32, ()> = Goals::default();
        for k in 0..(KEPT_ENDED as u32 + 5) {
            g.propose(k, k as u64, ());
            g.accept(k as u64, k as f64);
            g.end(k as u64, Outcome::of(&GoalEnd::Succeeded));
        }
        assert_eq!(g.statuses().count(), KEPT_ENDED);
        assert_eq!(g.statuses().next().unwrap().0, 5);
    }

    #[test]
    fn outcomes_carry_nav2_codes_and_the_reason() {
        let o = Outcome::of(&GoalEnd::Aborted(Failure::OdomStale {
            seconds: 5.2,
            tolerance: 5.0,
        }));
        assert_eq!(
            (o.status, o.error_code),
            (Status::Aborted, error_code::TIMEOUT)
        );
        assert!(o.error_msg.contains("5.2 s"), "{}", o.error_msg);
        let o = Outcome::of(&GoalEnd::Refused(GoalRefused::Canceled));
        assert_eq!(
            (o.status, o.error_code),
            (Status::Aborted, error_code::UNKNOWN)
        );
        let o = Outcome::of(&GoalEnd::Preempted);
        assert_eq!(
            (o.status, o.error_code),
            (Status::Aborted, error_code::NONE)
        );
        assert_eq!(Outcome::of(&GoalEnd::Canceled).status, Status::Canceled);
    }

    #[test]
    fn a_prediction_measures_the_path() {
        let path = [
            State::new(0.0, 0.0, 0.0),
            State::new(3.0, 4.0, 0.0),
            State::new(3.0, 5.0, 1.0),
        ];
        assert_eq!(
            Prediction::of_path(&path, 10.0),
            Prediction {
                distance: 6.0,
                time: 0.2
            }
        );
        assert_eq!(Prediction::of_path(&[], 10.0).time, 0.0);
    }
}
