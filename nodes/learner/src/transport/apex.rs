//! Ape-X over DDS (Horgan et al. 2018, "Distributed Prioritized Experience Replay"):
//! actors publish their transitions as `pernav_msgs/msg/TransitionBatch` (reliable), the
//! learner publishes its Q-network as `pernav_msgs/msg/Weights` (reliable, transient local:
//! an actor that joins late gets the newest at once). Plain ROS 2 topics: `ros2 topic echo
//! /pernav/transitions` shows them, and a learner or actor on any host of the domain joins.

use std::time::Duration;

use pernav_msgs::pernav_msgs::{TransitionBatch, Weights};
use pernav_node::middleware::{Publisher, Subscription};
use pernav_node::{
    NameResolver,
    ros::{self, LATCHED},
};
use ros2_client::{
    QosProfile,
    qos::{History, WhenFull},
};

use super::{create, ros2::Participant};
pub use crate::config::apex::ApexConfig;
use crate::{rl::agent_config::Parameter, rl::replay::Transition, transport::TransportError};

/// Wall-clock now, for the header stamps of Ape-X messages.
pub fn wall_now() -> pernav_msgs::builtin_interfaces::Time {
    let since = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    pernav_msgs::builtin_interfaces::Time::from_nanos(since.as_nanos() as i64)
}

/// Transitions a learner keeps in its reader before it takes them (one poll's worth).
const TRANSITION_DEPTH: usize = 256;

/// Transitions: reliable, volatile, keep last [`TRANSITION_DEPTH`].
const TRANSITIONS: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .history(History::KeepLast {
        depth: TRANSITION_DEPTH,
    });

/// The actor's end: transitions out, weights in.
pub struct ActorLink {
    transitions: Publisher<TransitionBatch>,
    weights: Subscription<Weights>,
    participant: Participant,
}

/// How long an actor may take to stop after SIGINT or SIGTERM.
const STOP_GRACE: std::time::Duration = std::time::Duration::from_secs(3);

impl ActorLink {
    /// # Errors
    /// DDS entities cannot be created or a name is invalid.
    pub fn new(
        domain: u16,
        names: &NameResolver,
        config: &ApexConfig,
    ) -> Result<Self, TransportError> {
        let mut participant = Participant::new(domain, names)?;
        let node = &mut participant.node;
        let transitions = ros::publisher(node, names, &config.transitions_topic, TRANSITIONS)
            .map_err(create("transitions"))?;
        let weights = ros::subscription(node, names, &config.weights_topic, LATCHED)
            .map_err(create("weights"))?;
        Ok(Self {
            transitions,
            weights,
            participant,
        })
    }

    /// # Errors
    /// DDS refused the sample.
    pub fn publish(&self, batch: TransitionBatch) -> Result<(), TransportError> {
        self.transitions
            .publish(batch)
            .map_err(|e| TransportError::Silent(format!("publishing transitions: {e:?}")))
    }

    /// The newest weights that arrived since the last call, if any, with their
    /// publisher (a restarted learner is another one).
    pub fn newest_weights(&self) -> Option<(Weights, String)> {
        let mut newest = None;
        while let Ok(Some((w, info))) = self.weights.take() {
            newest = Some((w, format!("{:?}", info.publisher_gid())));
        }
        newest
    }

    /// The learner's current weights for a starting actor: waits up to `timeout` for the
    /// first, then `settle` more for the rest of what the learner's history sends a late
    /// joiner (samples not yet acknowledged by every reader come too, oldest first), and
    /// returns the newest.
    pub fn current_weights(
        &self,
        timeout: Duration,
        settle: Duration,
    ) -> Option<(Weights, String)> {
        let deadline = std::time::Instant::now() + timeout;
        let mut newest = None;
        while newest.is_none() && std::time::Instant::now() < deadline {
            newest = self.newest_weights();
            std::thread::sleep(Duration::from_millis(10));
        }
        newest.as_ref()?;
        let until = std::time::Instant::now() + settle;
        while std::time::Instant::now() < until {
            if let Some(w) = self.newest_weights() {
                newest = Some(w);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        newest
    }

    /// Set once SIGINT or SIGTERM arrives: the actor finishes its step and exits.
    pub fn stop_on_signal(&self) -> std::sync::Arc<std::sync::atomic::AtomicBool> {
        let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let set = flag.clone();
        self.participant.runtime.spawn(async move {
            ros::shutdown_signal().await;
            set.store(true, std::sync::atomic::Ordering::Relaxed);
            // The loop sees the flag at its next step; a lockstep step that waits for a
            // simulator that is gone (it re-sends until one answers) never would, so a second
            // signal, or a grace period, ends the process.
            tokio::select! {
                _ = ros::shutdown_signal() => {}
                _ = tokio::time::sleep(STOP_GRACE) => {}
            }
            tracing::warn!(
                "stop signal: no step finished within {STOP_GRACE:?} (no simulator?); exiting"
            );
            std::process::exit(0);
        });
        flag
    }

    /// Whether a learner reads our transitions.
    pub fn learner_present(&self) -> bool {
        self.transitions
            .get_subscription_count(&self.participant.node)
            > 0
    }
}

/// The learner's end: transitions in, weights out.
pub struct LearnerLink {
    transitions: Subscription<TransitionBatch>,
    weights: Publisher<Weights>,
    participant: Participant,
}

impl LearnerLink {
    /// # Errors
    /// DDS entities cannot be created or a name is invalid.
    pub fn new(
        domain: u16,
        names: &NameResolver,
        config: &ApexConfig,
    ) -> Result<Self, TransportError> {
        let mut participant = Participant::new(domain, names)?;
        let node = &mut participant.node;
        let transitions = ros::subscription(node, names, &config.transitions_topic, TRANSITIONS)
            .map_err(create("transitions"))?;
        let weights = ros::publisher(node, names, &config.weights_topic, LATCHED)
            .map_err(create("weights"))?;
        Ok(Self {
            transitions,
            weights,
            participant,
        })
    }

    /// Every batch that has arrived, waiting up to `timeout` for the first.
    pub fn poll(&self, timeout: Duration) -> Vec<TransitionBatch> {
        let mut batches = vec![];
        while let Ok(Some((b, _))) = self.transitions.take() {
            batches.push(b);
        }
        if batches.is_empty()
            && let Some(b) = self.participant.runtime.block_on(async {
                tokio::time::timeout(timeout, self.transitions.async_take())
                    .await
                    .ok()
                    .and_then(Result::ok)
                    .map(|(b, _)| b)
            })
        {
            batches.push(b);
            while let Ok(Some((b, _))) = self.transitions.take() {
                batches.push(b);
            }
        }
        batches
    }

    /// # Errors
    /// DDS refused the sample.
    pub fn publish_weights(&self, weights: Weights) -> Result<(), TransportError> {
        self.weights
            .publish(weights)
            .map_err(|e| TransportError::Silent(format!("publishing weights: {e:?}")))
    }

    /// Actors (readers of the weights) currently matched.
    pub fn actors_present(&self) -> usize {
        self.weights.get_subscription_count(&self.participant.node)
    }
}

/// Why a TransitionBatch was refused (the learner drops it and counts it).
#[derive(Debug, PartialEq, thiserror::Error)]
#[error("TransitionBatch.{field}: {reason}")]
pub struct BatchError {
    pub field: &'static str,
    pub reason: String,
}

/// A batch's transitions with their priorities, checked against the learner's network:
/// every array of the right length, actions in `0..n_actions`, every number finite,
/// steps at least 1.
///
/// # Errors
/// The first field that does not fit; the whole batch is refused then.
pub fn unpack(
    batch: &TransitionBatch,
    obs_dim: usize,
    n_actions: usize,
) -> Result<Vec<(Transition, f32)>, BatchError> {
    let err = |field, reason: String| Err(BatchError { field, reason });
    if batch.observation_dim as usize != obs_dim {
        return err(
            "observation_dim",
            format!("{} (the learner's is {obs_dim})", batch.observation_dim),
        );
    }
    let n = batch.actions.len();
    for (field, len) in [
        ("rewards", batch.rewards.len()),
        ("steps", batch.steps.len()),
        ("terminals", batch.terminals.len()),
        ("priorities", batch.priorities.len()),
    ] {
        if len != n {
            return err(field, format!("{len} values for {n} actions"));
        }
    }
    for (field, len) in [
        ("observations", batch.observations.len()),
        ("next_observations", batch.next_observations.len()),
    ] {
        if len != n * obs_dim {
            return err(field, format!("{len} values for {n} rows of {obs_dim}"));
        }
    }
    let e = batch.episode_returns.len();
    if batch.episode_steps.len() != e || batch.episode_outcomes.len() != e {
        return err(
            "episode_steps",
            "episode arrays of different lengths".into(),
        );
    }
    if let Some(o) = batch.episode_outcomes.iter().find(|o| **o > 2) {
        return err("episode_outcomes", format!("{o} is not 0, 1 or 2"));
    }
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let action = batch.actions[i];
        if !(0..n_actions as i32).contains(&action) {
            return err("actions", format!("{action} outside 0..{n_actions}"));
        }
        if batch.steps[i] == 0 {
            return err("steps", "0 (at least 1)".into());
        }
        let p = batch.priorities[i];
        if !p.is_finite() {
            return err("priorities", format!("{p}"));
        }
        let t = Transition {
            observation: batch.observations[i * obs_dim..(i + 1) * obs_dim].to_vec(),
            action: i64::from(action),
            reward: batch.rewards[i],
            next_observation: batch.next_observations[i * obs_dim..(i + 1) * obs_dim].to_vec(),
            terminal: batch.terminals[i],
            steps: u32::from(batch.steps[i]),
            // Actors run no teacher.
            demonstration: false,
        };
        if !t.is_finite() {
            return err("observations", format!("row {i} holds a non-finite value"));
        }
        out.push((t, p));
    }
    Ok(out)
}

/// `transitions` with their priorities as one TransitionBatch.
pub fn pack(transitions: &[(Transition, f32)], obs_dim: usize) -> TransitionBatch {
    let mut b = TransitionBatch {
        observation_dim: obs_dim as u32,
        ..Default::default()
    };
    for (t, p) in transitions {
        b.observations.extend_from_slice(&t.observation);
        b.actions.push(t.action as i32);
        b.rewards.push(t.reward);
        b.steps.push(t.steps.min(255) as u8);
        b.next_observations.extend_from_slice(&t.next_observation);
        b.terminals.push(t.terminal);
        b.priorities.push(*p);
    }
    b
}

/// The network as a Weights message.
pub fn weights_message(parameters: Vec<Parameter>, version: u32, updates: u64) -> Weights {
    let mut w = Weights {
        version,
        updates,
        ..Default::default()
    };
    for (name, shape, values) in parameters {
        w.names.push(name);
        w.ranks.push(shape.len() as u8);
        w.shapes.extend(shape);
        w.values.extend(values);
    }
    w
}

/// A Weights message back into (name, shape, values), checking that its arrays add up.
///
/// # Errors
/// The first inconsistency, naming the field.
pub fn weights_parameters(w: &Weights) -> Result<Vec<Parameter>, BatchError> {
    let err = |field, reason: String| Err(BatchError { field, reason });
    if w.ranks.len() != w.names.len() {
        return err(
            "ranks",
            format!("{} for {} names", w.ranks.len(), w.names.len()),
        );
    }
    let (mut shapes, mut values) = (w.shapes.iter(), w.values.iter());
    let mut out = vec![];
    for (name, &rank) in w.names.iter().zip(&w.ranks) {
        let shape: Vec<i64> = shapes.by_ref().take(rank.into()).copied().collect();
        if shape.len() != usize::from(rank) || shape.iter().any(|d| *d < 0) {
            return err(
                "shapes",
                format!("too few or negative dimensions for {name:?}"),
            );
        }
        let n = usize::try_from(shape.iter().product::<i64>()).unwrap_or(usize::MAX);
        let v: Vec<f32> = values.by_ref().take(n).copied().collect();
        if v.len() != n {
            return err("values", format!("too few values for {name:?}"));
        }
        out.push((name.clone(), shape, v));
    }
    if shapes.next().is_some() || values.next().is_some() {
        return err("values", "more shapes or values than the names use".into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn transition(action: i64) -> Transition {
        Transition {
            observation: vec![0.1, 0.2],
            action,
            reward: 1.5,
            next_observation: vec![0.3, 0.4],
            terminal: action == 1,
            steps: 3,
            demonstration: false,
        }
    }

    #[test]
    fn a_packed_batch_unpacks_to_the_same_transitions() {
        let ts = vec![(transition(0), 0.5), (transition(1), 2.0)];
        let b = pack(&ts, 2);
        assert_eq!(unpack(&b, 2, 5).unwrap(), ts);
    }

    #[test]
    fn bad_batches_are_refused_naming_the_field() {
        let good = pack(&[(transition(0), 0.5)], 2);
        type Spoil = Box<dyn Fn(&mut TransitionBatch)>;
        let cases: Vec<(&str, Spoil)> = vec![
            ("observation_dim", Box::new(|b| b.observation_dim = 3)),
            ("rewards", Box::new(|b| b.rewards.clear())),
            (
                "next_observations",
                Box::new(|b| b.next_observations.push(0.0)),
            ),
            ("actions", Box::new(|b| b.actions[0] = 9)),
            ("actions", Box::new(|b| b.actions[0] = -1)),
            ("steps", Box::new(|b| b.steps[0] = 0)),
            ("priorities", Box::new(|b| b.priorities[0] = f32::NAN)),
            (
                "observations",
                Box::new(|b| b.observations[0] = f32::INFINITY),
            ),
            ("observations", Box::new(|b| b.rewards[0] = f32::NAN)),
            ("episode_steps", Box::new(|b| b.episode_returns.push(1.0))),
        ];
        for (field, spoil) in cases {
            let mut b = good.clone();
            spoil(&mut b);
            assert_eq!(unpack(&b, 2, 5).unwrap_err().field, field);
        }
    }

    #[test]
    fn weights_round_trip_and_inconsistent_ones_are_refused() {
        let params = vec![
            (
                "a.weight".to_string(),
                vec![2, 3],
                (0..6).map(|v| v as f32).collect(),
            ),
            ("a.bias".to_string(), vec![2], vec![7.0, 8.0]),
        ];
        let w = weights_message(params.clone(), 4, 400);
        assert_eq!(weights_parameters(&w).unwrap(), params);
        let mut short = w.clone();
        short.values.pop();
        assert_eq!(weights_parameters(&short).unwrap_err().field, "values");
        let mut long = w.clone();
        long.shapes.push(1);
        assert_eq!(weights_parameters(&long).unwrap_err().field, "values");
        let mut ranks = w;
        ranks.ranks.pop();
        assert_eq!(weights_parameters(&ranks).unwrap_err().field, "ranks");
    }

    #[test]
    fn actor_epsilons_follow_the_ape_x_schedule() {
        let c = ApexConfig {
            actors: 8,
            ..Default::default()
        };
        assert!((c.epsilon(0) - 0.4).abs() < 1e-12);
        assert!((c.epsilon(7) - 0.4f64.powi(8)).abs() < 1e-12);
        assert!(c.epsilon(3) < c.epsilon(2));
        let one = ApexConfig::default();
        assert!((one.epsilon(0) - 0.4).abs() < 1e-12);
    }
}
