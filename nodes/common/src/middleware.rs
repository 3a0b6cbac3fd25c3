//! The middleware a node runs on, chosen as ROS 2 chooses it: `RMW_IMPLEMENTATION`.
//! DDS is the default (Fast DDS and Cyclone DDS peers speak it); `rmw_zenoh_cpp` puts
//! the node on Zenoh with rmw_zenoh's key expressions, attachments and liveliness
//! tokens (ros2-client's `zenoh` backend), so that rmw_zenoh peers and tools see it.
//!
//! The entity types here wrap either backend's, with the calls the nodes make; code
//! above them does not know which one it runs on.

// A node holds a handful of these for its lifetime; they are never moved in a hot path, so
// boxing the larger backend's variant would buy nothing.
#![allow(clippy::large_enum_variant)]

use futures::Stream;
use pernav_msgs::{RosAction, RosMessage};
use ros2_client::{
    Message, MessageInfo, Name, NodeName, NodeOptions, QosProfile, ReadResult, RmwRequestId,
    ServiceTypeName, WriteResult, dds,
};
use serde::{Serialize, de::DeserializeOwned};

use crate::error::RosError;

/// Which middleware `RMW_IMPLEMENTATION` names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Middleware {
    Dds,
    Zenoh,
}

impl Middleware {
    /// `RMW_IMPLEMENTATION` as rcl reads it: unset or empty is the default (DDS).
    ///
    /// # Errors
    /// A value that is no ROS 2 middleware, or Zenoh in a build without it.
    pub fn from_env() -> Result<Self, RosError> {
        Self::parse(std::env::var("RMW_IMPLEMENTATION").ok().as_deref())
    }

    /// # Errors
    /// As [`Self::from_env`].
    pub fn parse(value: Option<&str>) -> Result<Self, RosError> {
        match value.map(str::trim).unwrap_or("") {
            ""
            | "rmw_fastrtps_cpp"
            | "rmw_fastrtps_dynamic_cpp"
            | "rmw_cyclonedds_cpp"
            | "rmw_connextdds" => Ok(Self::Dds),
            "rmw_zenoh_cpp" if cfg!(feature = "zenoh") => Ok(Self::Zenoh),
            other => Err(RosError::Middleware(other.into())),
        }
    }
}

/// A ROS 2 context: a DDS participant or a Zenoh session.
#[derive(Clone)]
pub enum Context {
    Dds(dds::Context),
    #[cfg(feature = "zenoh")]
    Zenoh(ros2_client::zenoh::Context),
}

/// A node on either middleware.
pub enum Node {
    Dds(dds::Node),
    #[cfg(feature = "zenoh")]
    Zenoh {
        node: ros2_client::zenoh::Node,
        context: ros2_client::zenoh::Context,
    },
}

impl Context {
    /// The context for `domain` on the middleware `RMW_IMPLEMENTATION` names.
    ///
    /// # Errors
    /// A bad `RMW_IMPLEMENTATION`, or the participant or session cannot be created.
    pub fn new(domain: u16) -> Result<Self, RosError> {
        match Middleware::from_env()? {
            Middleware::Dds => crate::dds::context(domain).map(Self::Dds),
            #[cfg(feature = "zenoh")]
            Middleware::Zenoh => crate::zenoh_session::context(domain).map(Self::Zenoh),
            #[cfg(not(feature = "zenoh"))]
            Middleware::Zenoh => unreachable!("parse refuses Zenoh in a build without it"),
        }
    }

    pub fn middleware(&self) -> Middleware {
        match self {
            Self::Dds(_) => Middleware::Dds,
            #[cfg(feature = "zenoh")]
            Self::Zenoh(_) => Middleware::Zenoh,
        }
    }

    /// # Errors
    /// The backend refuses the node.
    pub fn new_node(&self, name: NodeName, options: NodeOptions) -> Result<Node, String> {
        match self {
            Self::Dds(c) => c
                .new_node(name, options)
                .map(Node::Dds)
                .map_err(|e| format!("{e:?}")),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(c) => c
                .new_node(name, options)
                .map(|node| Node::Zenoh {
                    node,
                    context: c.clone(),
                })
                .map_err(|e| format!("{e:?}")),
        }
    }
}

/// A future that runs the node's background work until the node is dropped: ros2-client's
/// spinner on DDS (graph and discovery), nothing on Zenoh (its session has threads).
pub type Spin = std::pin::Pin<Box<dyn std::future::Future<Output = ()> + Send>>;

impl Node {
    /// # Errors
    /// ros2-client cannot create the DDS spinner.
    pub fn spinner(&mut self) -> Result<Spin, String> {
        match self {
            Self::Dds(n) => {
                let spinner = n.spinner().map_err(|e| format!("{e:?}"))?;
                Ok(Box::pin(async move {
                    let _ = spinner.spin().await;
                }))
            }
            #[cfg(feature = "zenoh")]
            Self::Zenoh { .. } => Ok(Box::pin(async {})),
        }
    }

    /// A parameter's value in the node's store (what `ros2 param get` reads).
    pub fn get_parameter(&self, name: &str) -> Option<ros2_client::ParameterValue> {
        match self {
            Self::Dds(n) => n.get_parameter(name),
            #[cfg(feature = "zenoh")]
            Self::Zenoh { node, .. } => node.parameter_server()?.get_parameter(name),
        }
    }

    /// Sets a parameter from inside the node, through the same rules as a remote set.
    ///
    /// # Errors
    /// The store or its validator refuses the value.
    pub fn set_parameter(
        &self,
        name: &str,
        value: ros2_client::ParameterValue,
    ) -> Result<(), String> {
        match self {
            Self::Dds(n) => n.set_parameter(name, value),
            #[cfg(feature = "zenoh")]
            Self::Zenoh { node, .. } => match node.parameter_server() {
                Some(server) => server.set_parameter(name, value),
                None => Err("no parameter server".into()),
            },
        }
    }

    /// # Errors
    /// The backend refuses the entity.
    pub fn create_publisher<M: RosMessage>(
        &mut self,
        name: &Name,
        qos: QosProfile,
    ) -> Result<Publisher<M>, String> {
        match self {
            Self::Dds(n) => {
                let topic = dds_topic::<M>(n, name, &qos)?;
                n.create_publisher(&topic, Some(qos))
                    .map(Publisher::Dds)
                    .map_err(|e| format!("{e:?}"))
            }
            #[cfg(feature = "zenoh")]
            Self::Zenoh { node, .. } => node
                .create_publisher(&node.create_topic(name, M::type_name(), &qos), Some(qos))
                .map(Publisher::Zenoh)
                .map_err(|e| format!("{e:?}")),
        }
    }

    /// # Errors
    /// The backend refuses the entity.
    pub fn create_subscription<M: RosMessage>(
        &mut self,
        name: &Name,
        qos: QosProfile,
    ) -> Result<Subscription<M>, String> {
        match self {
            Self::Dds(n) => {
                let topic = dds_topic::<M>(n, name, &qos)?;
                n.create_subscription(&topic, Some(qos))
                    .map(Subscription::Dds)
                    .map_err(|e| format!("{e:?}"))
            }
            #[cfg(feature = "zenoh")]
            Self::Zenoh { node, .. } => node
                .create_subscription(&node.create_topic(name, M::type_name(), &qos), Some(qos))
                .map(Subscription::Zenoh)
                .map_err(|e| format!("{e:?}")),
        }
    }

    /// A client of `service`; `mapping` is DDS's request/reply mapping (Zenoh has one).
    ///
    /// # Errors
    /// The backend refuses the entity.
    pub fn create_client<Q, R>(
        &mut self,
        mapping: dds::ServiceMapping,
        service: &Name,
        service_type: &ServiceTypeName,
        qos: QosProfile,
    ) -> Result<Client<Q, R>, String>
    where
        Q: Message + Clone + 'static,
        R: Message + 'static,
    {
        match self {
            Self::Dds(n) => n
                .create_client::<Q, R>(mapping, service, service_type, qos.clone(), qos)
                .map(Client::Dds)
                .map_err(|e| format!("{e:?}")),
            #[cfg(feature = "zenoh")]
            Self::Zenoh { node, context } => node
                .create_client::<Q, R>(service, service_type)
                .map(|client| Client::Zenoh {
                    client,
                    context: context.clone(),
                    service: fully_qualified(service, node.name()),
                })
                .map_err(|e| format!("{e:?}")),
        }
    }

    /// A server of `service`.
    ///
    /// # Errors
    /// The backend refuses the entity.
    pub fn create_server<Q, R>(
        &mut self,
        mapping: dds::ServiceMapping,
        service: &Name,
        service_type: &ServiceTypeName,
        qos: QosProfile,
    ) -> Result<Server<Q, R>, String>
    where
        Q: Message + Clone + 'static,
        R: Message + 'static,
    {
        match self {
            Self::Dds(n) => n
                .create_server::<Q, R>(mapping, service, service_type, qos.clone(), qos)
                .map(Server::Dds)
                .map_err(|e| format!("{e:?}")),
            #[cfg(feature = "zenoh")]
            Self::Zenoh { node, .. } => node
                .create_server::<Q, R>(service, service_type)
                .map(Server::Zenoh)
                .map_err(|e| format!("{e:?}")),
        }
    }
}

impl Node {
    /// A server of the action `name`: its three services and two topics, named and typed as
    /// rcl_action names them (`<name>/_action/send_goal`, …). On DDS they take rcl_action's
    /// QoS (services and feedback reliable and volatile, `status` transient local keep last
    /// 1, which rclpy's clients ask for); on Zenoh the backend's own.
    ///
    /// # Errors
    /// The backend refuses an entity.
    pub fn create_action_server<A: RosAction>(
        &mut self,
        mapping: dds::ServiceMapping,
        name: &Name,
        services: QosProfile,
        status: QosProfile,
    ) -> Result<ActionServer<A>, String> {
        match self {
            Self::Dds(n) => n
                .create_action_server::<A::Goal, A::Result, A::Feedback>(
                    mapping,
                    name,
                    &A::type_name(),
                    ros2_client::action::ActionServerQosPolicies {
                        goal_service: services.clone(),
                        result_service: services.clone(),
                        cancel_service: services.clone(),
                        feedback_publisher: services,
                        status_publisher: status,
                    },
                )
                .map(ActionServer::Dds)
                .map_err(|e| format!("{e:?}")),
            #[cfg(feature = "zenoh")]
            Self::Zenoh { node, .. } => {
                let _ = (mapping, services, status);
                node.create_action_server::<A::Goal, A::Result, A::Feedback>(name, &A::type_name())
                    .map(ActionServer::Zenoh)
                    .map_err(|e| format!("{e:?}"))
            }
        }
    }
}

/// The action protocol's wire types, the same on both backends.
pub use ros2_client::action_msgs::{
    CancelGoalResponseEnum, GoalId, GoalInfo, GoalStatus, GoalStatusEnum,
};

/// An action server's entities on either middleware, with calls that never block: the
/// goal bookkeeping (which goal is accepted, executing, ended) is the caller's.
pub enum ActionServer<A: RosAction> {
    Dds(dds::ActionServer<A::Goal, A::Result, A::Feedback>),
    #[cfg(feature = "zenoh")]
    Zenoh(ros2_client::zenoh::ActionServer<A::Goal, A::Result, A::Feedback>),
}

impl<A: RosAction> ActionServer<A> {
    /// A goal sent, if one waits: (request, goal id, goal).
    pub fn take_goal(&self) -> Option<(RmwRequestId, GoalId, A::Goal)> {
        match self {
            Self::Dds(s) => match s.receive_goal() {
                Ok(Some((id, request))) => Some((id, request.goal_id, request.goal)),
                _ => None,
            },
            #[cfg(feature = "zenoh")]
            Self::Zenoh(s) => s.try_receive_goal(),
        }
    }

    /// # Errors
    /// The answer could not be sent.
    pub fn answer_goal(
        &self,
        request: RmwRequestId,
        accepted: bool,
        stamp: ros2_client::builtin_interfaces::Time,
    ) -> Result<(), String> {
        match self {
            Self::Dds(s) => s
                .send_goal_response(
                    request,
                    ros2_client::action::SendGoalResponse { accepted, stamp },
                )
                .map_err(|e| format!("{e:?}")),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(s) => {
                let _ = stamp;
                s.respond_goal(request, accepted)
                    .map_err(|e| format!("{e:?}"))
            }
        }
    }

    /// A cancel request, if one waits: which goal (zero: all) and accepted before when
    /// (zero: any time; Zenoh's backend does not pass it on, so always zero there).
    pub fn take_cancel(&self) -> Option<(RmwRequestId, GoalInfo)> {
        match self {
            Self::Dds(s) => match s.receive_cancel_request() {
                Ok(Some((id, request))) => Some((id, request.goal_info)),
                _ => None,
            },
            #[cfg(feature = "zenoh")]
            Self::Zenoh(s) => s.try_receive_cancel().map(|(id, goal_id)| {
                (
                    id,
                    GoalInfo {
                        goal_id,
                        stamp: ros2_client::builtin_interfaces::Time::ZERO,
                    },
                )
            }),
        }
    }

    /// # Errors
    /// The answer could not be sent.
    pub fn answer_cancel(
        &self,
        request: RmwRequestId,
        return_code: CancelGoalResponseEnum,
        goals_canceling: Vec<GoalInfo>,
    ) -> Result<(), String> {
        match self {
            Self::Dds(s) => s
                .send_cancel_response(
                    request,
                    ros2_client::action_msgs::CancelGoalResponse {
                        return_code,
                        goals_canceling,
                    },
                )
                .map_err(|e| format!("{e:?}")),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(s) => s
                .respond_cancel(request, return_code, goals_canceling)
                .map_err(|e| format!("{e:?}")),
        }
    }

    /// A result asked for, if one waits: (request, goal id).
    pub fn take_result_request(&self) -> Option<(RmwRequestId, GoalId)> {
        match self {
            Self::Dds(s) => match s.receive_result_request() {
                Ok(Some((id, request))) => Some((id, request.goal_id)),
                _ => None,
            },
            #[cfg(feature = "zenoh")]
            Self::Zenoh(s) => s.try_receive_result_request(),
        }
    }

    /// # Errors
    /// The answer could not be sent.
    pub fn answer_result(
        &self,
        request: RmwRequestId,
        status: GoalStatusEnum,
        result: A::Result,
    ) -> Result<(), String> {
        match self {
            Self::Dds(s) => s
                .send_result(
                    request,
                    ros2_client::action::GetResultResponse { status, result },
                )
                .map_err(|e| format!("{e:?}")),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(s) => s
                .respond_result(request, status as i8, result)
                .map_err(|e| format!("{e:?}")),
        }
    }

    pub fn feedback(&self, goal_id: GoalId, feedback: A::Feedback) {
        match self {
            Self::Dds(s) => {
                let _ = s.send_feedback(goal_id, feedback);
            }
            #[cfg(feature = "zenoh")]
            Self::Zenoh(s) => {
                let _ = s.publish_feedback(goal_id, feedback);
            }
        }
    }

    pub fn status(&self, status_list: Vec<GoalStatus>) {
        match self {
            Self::Dds(s) => {
                let _ =
                    s.send_goal_statuses(ros2_client::action_msgs::GoalStatusArray { status_list });
            }
            #[cfg(feature = "zenoh")]
            Self::Zenoh(s) => {
                let _ = s.publish_status(status_list);
            }
        }
    }
}

/// The DDS topic of `name` for message type `M`.
fn dds_topic<M: RosMessage>(
    node: &mut dds::Node,
    name: &Name,
    qos: &QosProfile,
) -> Result<rustdds::Topic, String> {
    node.create_topic(name, M::type_name(), qos)
        .map_err(|e| format!("creating topic: {e:?}"))
}

/// A name as the Zenoh graph cache keys it: absolute, or under the node's namespace.
#[cfg(feature = "zenoh")]
fn fully_qualified(name: &Name, node: &NodeName) -> String {
    let text = name.to_string();
    if text.starts_with('/') {
        text
    } else if node.namespace() == "/" {
        format!("/{text}")
    } else {
        format!("{}/{text}", node.namespace())
    }
}

pub enum Publisher<M: Serialize> {
    Dds(dds::Publisher<M>),
    #[cfg(feature = "zenoh")]
    Zenoh(ros2_client::zenoh::Publisher<M>),
}

impl<M: Serialize> Publisher<M> {
    /// # Errors
    /// The middleware could not take the message.
    pub fn publish(&self, message: M) -> WriteResult<(), M> {
        match self {
            Self::Dds(p) => p.publish(message),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(p) => p.publish(message),
        }
    }

    /// Subscriptions matched so far (DDS: matched readers; Zenoh: the graph's).
    pub fn get_subscription_count(&self, node: &Node) -> usize {
        match (self, node) {
            (Self::Dds(p), Node::Dds(n)) => p.get_subscription_count(n),
            #[cfg(feature = "zenoh")]
            (Self::Zenoh(p), Node::Zenoh { node, .. }) => p.get_subscription_count(node),
            #[cfg(feature = "zenoh")]
            _ => 0,
        }
    }
}

pub enum Subscription<M> {
    Dds(dds::Subscription<M>),
    #[cfg(feature = "zenoh")]
    Zenoh(ros2_client::zenoh::Subscription<M>),
}

impl<M: DeserializeOwned + 'static> Subscription<M> {
    /// The next message if one is waiting.
    ///
    /// # Errors
    /// An undecodable sample, or the middleware closed.
    pub fn take(&self) -> ReadResult<Option<(M, MessageInfo)>> {
        match self {
            Self::Dds(s) => s.take(),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(s) => s.try_take(),
        }
    }

    /// # Errors
    /// As [`Self::take`].
    pub async fn async_take(&self) -> ReadResult<(M, MessageInfo)> {
        match self {
            Self::Dds(s) => s.async_take().await,
            #[cfg(feature = "zenoh")]
            Self::Zenoh(s) => s.async_take().await,
        }
    }

    /// Every message as it arrives.
    pub fn async_stream(&self) -> impl Stream<Item = ReadResult<(M, MessageInfo)>> + '_ {
        match self {
            #[cfg(not(feature = "zenoh"))]
            Self::Dds(s) => s.async_stream(),
            #[cfg(feature = "zenoh")]
            Self::Dds(s) => futures::future::Either::Left(s.async_stream()),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(s) => futures::future::Either::Right(s.async_stream()),
        }
    }
}

pub enum Client<Q: Message, R: Message> {
    Dds(dds::Client<Q, R>),
    #[cfg(feature = "zenoh")]
    Zenoh {
        client: ros2_client::zenoh::Client<Q, R>,
        context: ros2_client::zenoh::Context,
        service: String,
    },
}

impl<Q, R> Client<Q, R>
where
    Q: Message + Clone + 'static,
    R: Message + 'static,
{
    /// Waits until a server of the service is discovered.
    pub async fn wait_for_service(&self, node: &Node) {
        match (self, node) {
            (Self::Dds(c), Node::Dds(n)) => c.wait_for_service(n).await,
            #[cfg(feature = "zenoh")]
            (
                Self::Zenoh {
                    context, service, ..
                },
                _,
            ) => context.wait_for_service_server(service).await,
            #[cfg(feature = "zenoh")]
            _ => std::future::pending().await,
        }
    }

    /// Calls the service and waits for its answer.
    ///
    /// # Errors
    /// The request could not be sent, or no answer came.
    pub async fn async_call_service(&self, request: Q) -> Result<R, String> {
        match self {
            Self::Dds(c) => c
                .async_call_service(request)
                .await
                .map_err(|e| format!("{e:?}")),
            #[cfg(feature = "zenoh")]
            Self::Zenoh { client, .. } => client
                .async_call(request)
                .await
                .map_err(|e| format!("{e:?}")),
        }
    }
}

pub enum Server<Q: Message, R: Message> {
    Dds(dds::Server<Q, R>),
    #[cfg(feature = "zenoh")]
    Zenoh(ros2_client::zenoh::Server<Q, R>),
}

impl<Q, R> Server<Q, R>
where
    Q: Message + Clone + 'static,
    R: Message + 'static,
{
    /// Every request as it arrives (an error: an undecodable or failed request).
    pub fn receive_request_stream(
        &self,
    ) -> impl Stream<Item = Result<(RmwRequestId, Q), String>> + '_ {
        use futures::StreamExt;
        fn dds<Q: Message + Clone + 'static, R: Message + 'static>(
            s: &dds::Server<Q, R>,
        ) -> impl Stream<Item = Result<(RmwRequestId, Q), String>> + '_ {
            s.receive_request_stream()
                .map(|r| r.map_err(|e| format!("{e:?}")))
        }
        match self {
            #[cfg(not(feature = "zenoh"))]
            Self::Dds(s) => dds(s),
            #[cfg(feature = "zenoh")]
            Self::Dds(s) => futures::future::Either::Left(dds(s)),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(s) => {
                futures::future::Either::Right(futures::stream::unfold(s, |s| async move {
                    let request = s
                        .async_receive_request()
                        .await
                        .map_err(|e| format!("{e:?}"));
                    Some((request, s))
                }))
            }
        }
    }

    /// # Errors
    /// The answer could not be sent.
    pub async fn async_send_response(&self, id: RmwRequestId, response: R) -> Result<(), String> {
        match self {
            Self::Dds(s) => s
                .async_send_response(id, response)
                .await
                .map_err(|e| format!("{e:?}")),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(s) => s.send_response(id, response).map_err(|e| format!("{e:?}")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rmw_implementation_is_read_as_rcl_reads_it() {
        for dds in [
            None,
            Some(""),
            Some(" rmw_fastrtps_cpp "),
            Some("rmw_cyclonedds_cpp"),
        ] {
            assert_eq!(Middleware::parse(dds).unwrap(), Middleware::Dds, "{dds:?}");
        }
        let zenoh = Middleware::parse(Some("rmw_zenoh_cpp"));
        if cfg!(feature = "zenoh") {
            assert_eq!(zenoh.unwrap(), Middleware::Zenoh);
        } else {
            assert!(zenoh.unwrap_err().to_string().contains("`zenoh` feature"));
        }
        let err = Middleware::parse(Some("rmw_nosuch_cpp"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("RMW_IMPLEMENTATION") && err.contains("rmw_nosuch_cpp"),
            "{err}"
        );
    }
}
