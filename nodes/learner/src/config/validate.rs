//! What makes a configuration usable: each field in range and the sections consistent with
//! one another, the first problem named by its field.

use sim_stub::world::WorldSource;

use super::TrainConfig;
use crate::{env::RouteSource, rl::agent_config::TargetUpdate};

impl TrainConfig {
    /// # Errors
    /// The first unusable field, named.
    pub fn validate(&self) -> Result<(), String> {
        let check = |ok: bool, field: &str, why: &str| {
            if ok {
                Ok(())
            } else {
                Err(format!("parameter `{field}`: {why}"))
            }
        };
        self.imperfect
            .validate()
            .map_err(|(field, why)| format!("parameter `imperfect.{field}`: {why}"))?;
        self.drive
            .validate()
            .map_err(|(field, why)| format!("parameter `drive.{field}`: {why}"))?;
        if let Some(mount) = &self.lidar_mount {
            sim_stub::world::spec::validate_mount(mount)
                .map_err(|why| format!("parameter `lidar_mount`: {why}"))?;
        }
        self.scan_filter
            .validate()
            .map_err(|(field, why)| format!("parameter `scan_filter.{field}`: {why}"))?;
        check(
            self.episodes > 0 || self.steps > 0,
            "episodes",
            "and `steps` cannot both be 0 (no budget)",
        )?;
        check(
            (1..=1024).contains(&self.envs),
            "envs",
            "must be in 1..=1024",
        )?;
        check(
            (1..=256).contains(&self.ros2.robots),
            "ros2.robots",
            "must be in 1..=256",
        )?;
        check(
            self.ros2.first_robot.is_none_or(|f| f < 65_536),
            "ros2.first_robot",
            "must be below 65536",
        )?;
        let teacher = &self.teacher;
        check(
            (0.0..=1.0).contains(&teacher.fraction),
            "teacher.fraction",
            "must be in 0..=1",
        )?;
        check(
            (0.0..=1.0).contains(&teacher.until),
            "teacher.until",
            "must be in 0..=1",
        )?;
        let a = &self.apex;
        check(
            (1..=4096).contains(&a.batch),
            "apex.batch",
            "must be in 1..=4096",
        )?;
        check(
            a.weights_every >= 1,
            "apex.weights_every",
            "must be at least 1",
        )?;
        // Below twice the publication interval an actor could wait for a backlog figure
        // the learner never publishes (it publishes every `weights_every` updates).
        check(
            a.max_backlog == 0 || a.max_backlog >= 2 * a.weights_every,
            "apex.max_backlog",
            "must be 0 (never pause) or at least twice apex.weights_every",
        )?;
        let r = &self.route;
        // A new world each episode has no one file to plan on.
        check(
            !(WorldSource::is_per_episode(&self.world)
                && self.needs_route()
                && r.source == RouteSource::World),
            "route.source",
            "`world` plans on one world file, but `world` draws a new world each episode: use \
             `map` (the map of each episode's world)",
        )?;
        check(
            r.plan_goal_tolerance.is_finite() && r.plan_goal_tolerance > 0.0,
            "route.plan_goal_tolerance",
            "must be finite and positive",
        )?;
        check(
            r.wait_warn_every.is_finite() && (0.01..=3600.0).contains(&r.wait_warn_every),
            "route.wait_warn_every",
            "must be in 0.01..=3600 seconds",
        )?;
        check(
            (1..=1024).contains(&a.actors),
            "apex.actors",
            "must be in 1..=1024",
        )?;
        check(
            a.epsilon_base > 0.0 && a.epsilon_base <= 1.0,
            "apex.epsilon_base",
            "must be in (0, 1]",
        )?;
        check(
            a.epsilon_alpha.is_finite() && a.epsilon_alpha >= 0.0,
            "apex.epsilon_alpha",
            "must be finite and not negative",
        )?;
        for (field, topic) in [
            ("apex.transitions_topic", &a.transitions_topic),
            ("apex.weights_topic", &a.weights_topic),
        ] {
            check(
                pernav_node::NameResolver::new("/", "learner", &[])
                    .and_then(|r| r.resolve(topic))
                    .is_ok(),
                field,
                "must be a valid ROS 2 topic name",
            )?;
        }
        check(
            self.buffer_size >= self.batch_size && self.buffer_size <= 50_000_000,
            "buffer_size",
            "must be at least batch_size and at most 5e7",
        )?;
        check(
            self.batch_size > 0 && self.batch_size <= 65_536,
            "batch_size",
            "must be in 1..=65536",
        )?;
        check(
            self.replay_ratio.is_finite() && self.replay_ratio > 0.0 && self.replay_ratio <= 64.0,
            "replay_ratio",
            "must be in (0, 64] gradient steps per environment step",
        )?;
        check(
            (1..=100).contains(&self.agent.n_step),
            "agent.n_step",
            "must be in 1..=100",
        )?;
        check(
            self.agent.learning_rate_end >= 0.0 && self.agent.learning_rate_end.is_finite(),
            "agent.learning_rate_end",
            "must be zero (constant) or positive",
        )?;
        check(
            self.agent.learning_rate_end == 0.0
                || self.agent.learning_rate_end == self.agent.learning_rate
                || self.agent.optimizer != crate::rl::agent_config::Optimizer::Rmsprop,
            "agent.learning_rate_end",
            "a schedule needs Adam or SGD (libtorch's RMSprop fixes its rate)",
        )?;
        for (name, v) in [
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
        ] {
            check((0.0..=1.0).contains(&v), name, "must be in [0, 1]")?;
        }
        check(
            (0.0..=1.0).contains(&self.agent.gamma),
            "agent.gamma",
            "must be in [0, 1]",
        )?;
        check(
            self.agent.learning_rate.is_finite() && self.agent.learning_rate > 0.0,
            "agent.learning_rate",
            "must be positive",
        )?;
        check(
            self.agent.grad_clip_norm.is_finite() && self.agent.grad_clip_norm >= 0.0,
            "agent.grad_clip_norm",
            "must be zero or positive",
        )?;
        check(
            (1..=4096).contains(&self.agent.hidden),
            "agent.hidden",
            "must be in 1..=4096",
        )?;
        check(
            (1..=crate::rl::agent_config::MAX_DEPTH).contains(&self.agent.depth),
            "agent.depth",
            "must be in 1..=4 (hidden layers of the feed-forward network)",
        )?;
        if self.agent.recurrent {
            check(
                (1..=4096).contains(&self.agent.recurrent_hidden),
                "agent.recurrent_hidden",
                "must be in 1..=4096",
            )?;
            check(
                (1..=1000).contains(&self.agent.unroll),
                "agent.unroll",
                "must be in 1..=1000 steps",
            )?;
            check(
                self.agent.burn_in <= 1000,
                "agent.burn_in",
                "must be at most 1000 steps",
            )?;
            check(
                (0.0..=1.0).contains(&self.agent.priority_eta),
                "agent.priority_eta",
                "must be in [0, 1]",
            )?;
            check(
                !self.checkpoint_replay,
                "checkpoint_replay",
                "a recurrent agent's sequence replay is not saved in checkpoints (set it false)",
            )?;
        }
        check(
            (0.0..=100.0).contains(&self.agent.margin_loss),
            "agent.margin_loss",
            "must be in [0, 100]",
        )?;
        check(
            self.agent.margin.is_finite() && self.agent.margin > 0.0 && self.agent.margin <= 100.0,
            "agent.margin",
            "must be in (0, 100]",
        )?;
        check(
            self.agent.margin_loss == 0.0 || !self.agent.recurrent,
            "agent.margin_loss",
            "applies to a feed-forward agent's transitions (a recurrent one trains on sequences)",
        )?;
        if self.agent.target_update == TargetUpdate::Polyak {
            check(
                self.agent.tau > 0.0 && self.agent.tau <= 1.0,
                "agent.tau",
                "must be in (0, 1]",
            )?;
        } else {
            check(
                self.agent.target_update_every > 0,
                "agent.target_update_every",
                "must be positive",
            )?;
        }
        check(
            self.per.alpha >= 0.0 && self.per.alpha.is_finite(),
            "per.alpha",
            "must be zero or positive",
        )?;
        check(
            (0.0..=1.0).contains(&self.per.beta_start),
            "per.beta_start",
            "must be in [0, 1]",
        )?;
        check(
            self.per.epsilon > 0.0 && self.per.epsilon.is_finite(),
            "per.epsilon",
            "must be positive",
        )?;
        check(
            self.control_period.is_finite()
                && self.control_period > 0.0
                && self.control_period <= 10.0,
            "control_period",
            "must be in (0, 10] s",
        )?;
        check(
            self.physics_rate.is_finite()
                && self.physics_rate > 0.0
                && self.physics_rate <= 10_000.0,
            "physics_rate",
            "must be in (0, 10000] Hz",
        )?;
        check(
            self.reward.path_inflation.is_finite()
                && (0.0..=5.0).contains(&self.reward.path_inflation),
            "reward.path_inflation",
            "must be in [0, 5] metres",
        )?;
        check(
            self.reward.path_inflation_weight.is_finite()
                && (0.0..=100.0).contains(&self.reward.path_inflation_weight),
            "reward.path_inflation_weight",
            "must be in [0, 100]",
        )?;
        check(
            self.reward.revisit.is_finite() && (-100.0..=0.0).contains(&self.reward.revisit),
            "reward.revisit",
            "must be in [-100, 0] (a cost per step on the robot's own trail)",
        )?;
        check(
            self.reward.turn.is_finite() && (-100.0..=0.0).contains(&self.reward.turn),
            "reward.turn",
            "must be in [-100, 0] (a cost per step on the squared yaw rate)",
        )?;
        check(
            self.reward.max_steps > 0,
            "reward.max_steps",
            "must be positive",
        )?;
        self.observation.validate()?;
        for (asked, name) in [
            (self.agent.mirror, "agent.mirror"),
            (self.agent.mirror_replay, "agent.mirror_replay"),
        ] {
            if asked {
                check(
                    !self.agent.recurrent,
                    name,
                    "a recurrent network's state has no mirrored twin (set agent.recurrent false)",
                )?;
                crate::env::mirror::mirror(&self.observation, &self.actions)
                    .map_err(|e| format!("parameter `{name}`: {e}"))?;
            }
        }
        self.shield.validate()?;
        self.tracker.validate()?;
        let r = &self.ros2;
        for (name, v) in [
            ("ros2.step_timeout", r.step_timeout),
            ("ros2.wait_warn_every", r.wait_warn_every),
        ] {
            check(
                v.is_finite() && v > 0.0 && v <= 3600.0,
                name,
                "must be in (0, 3600] seconds",
            )?;
        }
        for (name, v) in [
            ("ros2.max_skew", r.max_skew),
            ("ros2.reset_settle", r.reset_settle),
            ("ros2.tf_wait", r.tf_wait),
        ] {
            check(
                v.is_finite() && (0.0..=60.0).contains(&v),
                name,
                "must be in [0, 60] seconds",
            )?;
        }
        check(
            r.goals.iter().flatten().all(|v| v.is_finite()),
            "ros2.goals",
            "must be finite [x, y] pairs",
        )?;
        check(
            !(self.parallel_updates && self.agent.recurrent),
            "parallel_updates",
            "a recurrent agent learns from sequences on the loop's own thread: set it false",
        )?;
        check(
            self.threads > 0 && self.threads <= 256,
            "threads",
            "must be in 1..=256",
        )?;
        self.actions.validate()
    }
}
