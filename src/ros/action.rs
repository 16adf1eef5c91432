//! An action server's five endpoints, under the names and types rcl gives them
//! (`<action>/_action/send_goal`, `cancel_goal`, `get_result`, `feedback`, `status`), for a
//! [`RosActionType`]. They only carry messages: which goal is accepted, when it ends and what
//! a cancel request cancels is [`Goals`]' (ROS-free) business.
//!
//! `ros2_client::action::AsyncActionServer` is not used: it answers SendGoal at once (a goal
//! is only accepted here once it is certified) and waits for the result request inside its
//! `send_result_response`, where two goals ending together can take each other's request.

use super::msg::action_msgs::CancelGoalRequest;
use super::msg::builtin_interfaces::{Time, TimeExt};
use super::msg::RosActionType;
use super::{latched, reliable, RosError};
use crate::control::action::{Goals, Outcome, Status};
use ros2_client::action::{
    FeedbackMessage, GetResultRequest, GetResultResponse, GoalId, GoalInfo, GoalStatusEnum,
    SendGoalRequest, SendGoalResponse,
};
use ros2_client::action_msgs::{
    CancelGoalResponse, CancelGoalResponseEnum, GoalStatus, GoalStatusArray,
};
use ros2_client::{
    Message, MessageTypeName, Name, Node, Publisher, Server, ServiceMapping, ServiceTypeName,
};

pub use ros2_client::service::RmwRequestId;

/// The goal handles of an action server on DDS: UUID goal ids, DDS request ids.
pub type ActionGoals = Goals<GoalId, RmwRequestId>;

/// The SendGoal server of action `A`.
pub type SendGoalServer<A> = Server<SendGoalRequest<<A as RosActionType>::Goal>, SendGoalResponse>;
/// The CancelGoal server.
pub type CancelServer = Server<CancelGoalRequest, CancelGoalResponse>;
/// The GetResult server of action `A`.
pub type ResultServer<A> =
    Server<GetResultRequest, GetResultResponse<<A as RosActionType>::Result>>;

/// The endpoints of an action server for `A`.
pub struct ActionEndpoints<A: RosActionType> {
    /// `_action/send_goal`.
    pub send_goal: SendGoalServer<A>,
    /// `_action/cancel_goal`.
    pub cancel: CancelServer,
    /// `_action/get_result`.
    pub get_result: ResultServer<A>,
    feedback: Publisher<FeedbackMessage<A::Feedback>>,
    status: Publisher<GoalStatusArray>,
    name: String,
}

fn status_enum(s: Status) -> GoalStatusEnum {
    match s {
        Status::Unknown => GoalStatusEnum::Unknown,
        Status::Accepted => GoalStatusEnum::Accepted,
        Status::Executing => GoalStatusEnum::Executing,
        Status::Canceling => GoalStatusEnum::Canceling,
        Status::Succeeded => GoalStatusEnum::Succeeded,
        Status::Canceled => GoalStatusEnum::Canceled,
        Status::Aborted => GoalStatusEnum::Aborted,
    }
}

impl<A: RosActionType> ActionEndpoints<A> {
    /// The endpoints of action `name` on `node`, with rcl's default action QoS: services and
    /// feedback reliable and volatile, status reliable and transient local (keep last 1).
    pub fn new(node: &mut Node, name: &Name) -> Result<Self, RosError> {
        let t = A::type_name();
        let base = format!("{name}/_action");
        let part = |part: &str| {
            let what = format!("action {name} ({part})");
            Name::new(&base, part)
                .map_err(RosError::dds(what.clone()))
                .map(|n| (n, what))
        };
        let (n, what) = part("send_goal")?;
        let send_goal = server(node, &n, t.dds_action_service("_SendGoal"), &what)?;
        let (n, what) = part("cancel_goal")?;
        let cancel_type = ros2_client::ServiceTypeName::new("action_msgs", "CancelGoal");
        let cancel = server(node, &n, cancel_type, &what)?;
        let (n, what) = part("get_result")?;
        let get_result = server(node, &n, t.dds_action_service("_GetResult"), &what)?;
        let (n, what) = part("feedback")?;
        let feedback_type = t.dds_action_topic("_FeedbackMessage");
        let feedback = publisher(node, &n, feedback_type, reliable(10), &what)?;
        let (n, what) = part("status")?;
        let status_type = MessageTypeName::new("action_msgs", "GoalStatusArray");
        let status = publisher(node, &n, status_type, latched(), &what)?;
        Ok(ActionEndpoints {
            send_goal,
            cancel,
            get_result,
            feedback,
            status,
            name: name.to_string(),
        })
    }

    fn sent<E: std::fmt::Display>(&self, what: &str, r: Result<(), E>) {
        super::sent(&format!("{}: {what}", self.name), r);
    }

    /// Answers SendGoal request `q`.
    pub fn answer_goal(&self, q: RmwRequestId, accepted: bool, stamp: Time) {
        let r = self
            .send_goal
            .send_response(q, SendGoalResponse { accepted, stamp });
        self.sent("goal response", r);
    }

    /// Answers GetResult request `q` with `outcome` and its result message.
    pub fn answer_result(&self, q: RmwRequestId, outcome: &Outcome, result: A::Result) {
        let status = status_enum(outcome.status);
        let r = self
            .get_result
            .send_response(q, GetResultResponse { status, result });
        self.sent("result", r);
    }

    /// Answers CancelGoal request `q` for goal `asked` (`None`: the zero id): the goals now
    /// canceling, with their stamps. None canceling: `UnknownGoal` for an id never seen,
    /// `GoalTerminated` for one that has ended, else `Rejected`.
    pub fn answer_cancel(
        &self,
        q: RmwRequestId,
        asked: Option<GoalId>,
        canceling: &[(GoalId, f64)],
        goals: &ActionGoals,
    ) {
        let return_code = match (canceling.is_empty(), asked) {
            (false, _) => CancelGoalResponseEnum::None,
            (true, Some(id)) if !goals.knows(id) => CancelGoalResponseEnum::UnknownGoal,
            (true, Some(id)) if goals.has_ended(id) => CancelGoalResponseEnum::GoalTerminated,
            (true, _) => CancelGoalResponseEnum::Rejected,
        };
        let goals_canceling = canceling
            .iter()
            .map(|&(goal_id, t)| GoalInfo {
                goal_id,
                stamp: Time::from_secs_f64(t),
            })
            .collect();
        let r = self.cancel.send_response(
            q,
            CancelGoalResponse {
                return_code,
                goals_canceling,
            },
        );
        self.sent("cancel response", r);
    }

    /// Publishes feedback for goal `id`.
    pub fn publish_feedback(&self, id: GoalId, feedback: A::Feedback) {
        let r = self.feedback.publish(FeedbackMessage {
            goal_id: id,
            feedback,
        });
        self.sent("feedback", r);
    }

    /// Publishes the status list of `goals`.
    pub fn publish_statuses(&self, goals: &ActionGoals) {
        let status_list = goals
            .statuses()
            .map(|(goal_id, t, s)| GoalStatus {
                goal_info: GoalInfo {
                    goal_id,
                    stamp: Time::from_secs_f64(t),
                },
                status: status_enum(s),
            })
            .collect();
        let r = self.status.publish(GoalStatusArray { status_list });
        self.sent("status", r);
    }
}

fn server<Req: Message + Clone + 'static, Resp: Message + 'static>(
    node: &mut Node,
    name: &Name,
    ty: ServiceTypeName,
    what: &str,
) -> Result<Server<Req, Resp>, RosError> {
    node.create_server(
        ServiceMapping::Enhanced,
        name,
        &ty,
        reliable(10),
        reliable(10),
    )
    .map_err(RosError::dds(what.to_string()))
}

fn publisher<M: Message>(
    node: &mut Node,
    name: &Name,
    ty: MessageTypeName,
    qos: ros2_client::QosProfile,
    what: &str,
) -> Result<Publisher<M>, RosError> {
    let topic = node
        .create_topic(name, ty, &qos)
        .map_err(RosError::dds(what.to_string()))?;
    node.create_publisher(&topic, Some(qos))
        .map_err(RosError::dds(what.to_string()))
}

/// The zero goal id of a cancel request means "every goal" (with the stamp's restriction).
pub fn cancel_target(info: &GoalInfo) -> (Option<GoalId>, f64) {
    let id = (info.goal_id != GoalId::ZERO).then_some(info.goal_id);
    (id, info.stamp.as_secs_f64())
}
