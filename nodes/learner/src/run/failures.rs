//! Failure report of an evaluation: where each collision and timeout happened, how fast the
//! robot was going, how far the nearest obstacle really was, and whether the learner's
//! collision rule (minimum scan range below a threshold) agrees with the simulator's contact
//! (the disc touching a surface), judged from the world's exact geometry.

use std::path::Path;

use serde::{Deserialize, Serialize};
use sim_stub::World;

use crate::{config::TrainConfig, env::Outcome, eval::Trial};

/// The simulator stops a disc this close to a surface (its contact gap, with slack).
const CONTACT: f64 = 3e-3;
/// Slack on the scan's minimum range against exact geometry (beams are 1° apart).
const SCAN_SLACK: f64 = 0.01;

/// One failed trial, where it ended.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Failure {
    pub index: u32,
    pub seed: u64,
    pub outcome: Outcome,
    pub steps: u32,
    pub position: [f64; 2],
    pub goal: [f64; 2],
    pub goal_distance: f64,
    /// Forward and angular speed at the end (odometry).
    pub speed: [f64; 2],
    /// The smallest scan range at the end, metres from the lidar at the robot centre.
    pub scan_min_range: f64,
    /// Exact distance from the robot centre to the nearest static surface.
    pub obstacle_distance: f64,
    /// A collision with a mover: the scan met something within the threshold where no
    /// static surface is (the world has movers).
    #[serde(default)]
    pub with_mover: bool,
    /// The oracle's verdict on the same trial (with `eval --oracle-verdicts`): solved means
    /// the failure was avoidable, unsolvable that no method could have reached the goal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub oracle: Option<crate::oracle::Verdict>,
    /// Among movers: the smallest gap to one over the trial, metres (the simulator's truth).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_mover_gap: Option<f64>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct FailureReport {
    pub trials: u32,
    pub collisions: u32,
    pub timeouts: u32,
    /// Collisions at more than half the top speed.
    pub collisions_at_speed: u32,
    /// Of the collisions, those with a mover (the rest are with walls and obstacles).
    #[serde(default)]
    pub mover_collisions: u32,
    /// Timeouts that ended within 0.5 m of the goal, and those that drove less than 0.5 m.
    pub timeouts_near_goal: u32,
    pub timeouts_stuck: u32,
    /// Path points (any trial) where the disc touched a surface but the episode went on:
    /// contacts the learner's rule missed. Must be 0.
    pub missed_contacts: u32,
    /// Collisions called where the exact nearest surface was further than the threshold
    /// (plus slack): the scan disagreeing with geometry. Must be 0.
    pub false_collisions: u32,
    /// With the oracle's verdicts: the failures it solved (avoidable), showed unsolvable
    /// (unavoidable) or ran out of budget on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub against_oracle: Option<[u32; 3]>,
    /// Among movers, over every trial: the mean smallest gap to one (metres) and the mean
    /// share of steps within 0.2 m of one (discomfort).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_min_mover_gap: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_discomfort: Option<f64>,
    pub failures: Vec<Failure>,
}

/// Of `trials` on `world` (a name, `gen:` families included: each trial's own world is
/// drawn again from its seed), the collisions with a mover: nothing static within the
/// collision distance where the robot ended.
///
/// # Errors
/// The world cannot be loaded.
pub fn mover_collisions(
    world: &str,
    trials: &[Trial],
    collision_distance: f64,
) -> Result<u32, String> {
    use sim_stub::world::{WorldSource, generate};
    let source = WorldSource::load(world).map_err(|e| format!("world {world:?}: {e}"))?;
    let mut count = 0;
    for t in trials
        .iter()
        .filter(|t| t.result.outcome == Some(Outcome::Collision))
    {
        let own;
        let w = match &source {
            WorldSource::Fixed(w) => w.as_ref(),
            WorldSource::PerEpisode(recipe) => {
                own = generate::world(*recipe, generate::world_seed(t.seed))
                    .map_err(|e| format!("world {world:?}, trial {}: {e}", t.index))?;
                &own
            }
        };
        if w.spec.movers.is_empty() {
            continue;
        }
        let p = t.result.final_position;
        count += u32::from(w.distance_to_obstacles(p) > collision_distance + SCAN_SLACK);
    }
    Ok(count)
}

impl FailureReport {
    /// `eval --report DIR`: the report of `trials` on the config's world and the first
    /// dozen trials drawn on its map, both in `dir`; with `oracle`, each failure beside the
    /// oracle's verdict on its trial.
    ///
    /// # Errors
    /// The world cannot be loaded (a report needs its map), or a file not written.
    pub fn write_with_trajectories(
        dir: &Path,
        title: &str,
        config: &TrainConfig,
        trials: &[Trial],
        oracle: Option<&[crate::oracle::OracleTrial]>,
    ) -> Result<Self, String> {
        let world = World::load(&config.world)
            .map_err(|e| format!("world {:?} (the report needs its map): {e}", config.world))?;
        let mut report = Self::new(&world, config, trials);
        if let Some(verdicts) = oracle {
            report.with_oracle(verdicts);
        }
        report.write(dir, title, &config.world, trials)?;
        let shown = trials.len().min(12);
        crate::run::figures::trials_on_map(
            &dir.join("trajectories.png"),
            &config.world,
            &format!(
                "{title}: the first {shown} trials (green goal, red collision, orange timeout)"
            ),
            &trials[..shown],
        )?;
        Ok(report)
    }

    /// Each failure beside the oracle's verdict on the same trial (matched by index; the
    /// verdicts must come from the same trials, which the caller checks).
    pub fn with_oracle(&mut self, verdicts: &[crate::oracle::OracleTrial]) {
        use crate::oracle::Verdict;
        let mut split = [0u32; 3];
        for f in &mut self.failures {
            f.oracle = verdicts
                .iter()
                .find(|v| v.index == f.index)
                .map(|v| v.verdict.clone());
            match &f.oracle {
                Some(Verdict::Solved { .. }) => split[0] += 1,
                Some(Verdict::Unsolvable) => split[1] += 1,
                _ => split[2] += 1,
            }
        }
        self.against_oracle = Some(split);
    }

    /// One line on where the report is and what it found.
    pub fn headline(&self, dir: &Path) -> String {
        format!(
            "{} ({} collisions, {} timeouts; collision rule {})",
            dir.join("failures.md").display(),
            self.collisions,
            self.timeouts,
            if self.rule_agrees() {
                "agrees with contact"
            } else {
                "DISAGREES with contact"
            }
        )
    }

    /// # Panics
    /// Never: trials without recorded paths are counted but not placed.
    pub fn new(world: &World, config: &TrainConfig, trials: &[Trial]) -> Self {
        let radius = world.spec.robot.radius;
        let threshold = config.reward.collision_distance;
        let top_speed = config.actions.linear.iter().copied().fold(0.0, f64::max);
        let has_movers = !world.spec.movers.is_empty();
        let mut report = Self {
            trials: trials.len() as u32,
            ..Self::default()
        };
        for t in trials {
            let r = &t.result;
            let Some(outcome) = r.outcome else { continue };
            let path = &r.path;
            // Every point but a collision's last must be clear of contact.
            let checked = if outcome == Outcome::Collision {
                path.len().saturating_sub(1)
            } else {
                path.len()
            };
            report.missed_contacts += path[..checked]
                .iter()
                .filter(|p| world.distance_to_obstacles(**p) - radius < CONTACT)
                .count() as u32;
            if outcome == Outcome::Goal {
                continue;
            }
            let (Some(&position), Some(goal)) = (path.last(), r.goal) else {
                continue;
            };
            let obstacle_distance = world.distance_to_obstacles(position);
            let goal_distance = (goal[0] - position[0]).hypot(goal[1] - position[1]);
            // Nothing static within the threshold: a mover if the world has them, else the
            // scan disagreeing with geometry.
            let unexplained =
                outcome == Outcome::Collision && obstacle_distance > threshold + SCAN_SLACK;
            match outcome {
                Outcome::Collision => {
                    report.collisions += 1;
                    if unexplained && has_movers {
                        report.mover_collisions += 1;
                    } else if unexplained {
                        report.false_collisions += 1;
                    }
                    if r.final_speed[0].abs() > 0.5 * top_speed {
                        report.collisions_at_speed += 1;
                    }
                }
                _ => {
                    report.timeouts += 1;
                    report.timeouts_near_goal += u32::from(goal_distance < 0.5);
                    report.timeouts_stuck += u32::from(r.path_length < 0.5);
                }
            }
            report.failures.push(Failure {
                index: t.index,
                seed: t.seed,
                outcome,
                steps: r.steps,
                position,
                goal,
                goal_distance,
                speed: r.final_speed,
                scan_min_range: r.final_min_range,
                obstacle_distance,
                with_mover: unexplained && has_movers,
                oracle: None,
                min_mover_gap: r.min_mover_gap,
            });
        }
        let mean = |f: fn(&Trial) -> Option<f64>| {
            let x: Vec<f64> = trials.iter().filter_map(f).collect();
            (!x.is_empty()).then(|| x.iter().sum::<f64>() / x.len() as f64)
        };
        report.mean_min_mover_gap = mean(|t| t.result.min_mover_gap);
        report.mean_discomfort = mean(|t| t.result.discomfort);
        report
    }

    /// Whether the learner's collision rule and the simulator's contact agree on every trial.
    pub fn rule_agrees(&self) -> bool {
        self.missed_contacts == 0 && self.false_collisions == 0
    }

    /// A Markdown summary and one row per failure.
    pub fn markdown(&self, title: &str) -> String {
        let mut s = format!(
            "# Failure report: {title}\n\n\
             | trials | collisions | with movers | at > half speed | timeouts | near goal (< 0.5 m) | stuck (< 0.5 m driven) | missed contacts | false collisions |\n\
             |---|---|---|---|---|---|---|---|---|\n\
             | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n\n\
             Collision rule vs simulator contact: {}.\n\n{}{}\
             | trial | outcome | steps | x | y | v (m/s) | ω (rad/s) | scan min (m) | nearest surface (m) | to goal (m) | min gap to a mover (m) | oracle |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|\n",
            self.trials,
            self.collisions,
            self.mover_collisions,
            self.collisions_at_speed,
            self.timeouts,
            self.timeouts_near_goal,
            self.timeouts_stuck,
            self.missed_contacts,
            self.false_collisions,
            if self.rule_agrees() {
                "agree on every step of every trial"
            } else {
                "DISAGREE (see the counts above)"
            },
            match (self.mean_min_mover_gap, self.mean_discomfort) {
                (Some(gap), Some(d)) => format!(
                    "Among movers, over every trial: smallest gap to one {gap:.3} m (mean), \
                     discomfort {:.1} % of steps within 0.2 m of one.\n\n",
                    100.0 * d
                ),
                _ => String::new(),
            },
            self.against_oracle.map_or(String::new(), |[a, u, k]| format!(
                "Against the oracle (told every mover's future) on the same trials: {a} avoidable \
                 (it reached the goal), {u} unavoidable (nothing can), {k} unknown (its search ran \
                 out of budget).\n\n"
            ))
        );
        for f in &self.failures {
            s += &format!(
                "| {} | {:?}{} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.3} | {:.3} | {:.2} | {} | {} |\n",
                f.index,
                f.outcome,
                if f.with_mover { " (mover)" } else { "" },
                f.steps,
                f.position[0],
                f.position[1],
                f.speed[0],
                f.speed[1],
                f.scan_min_range,
                f.obstacle_distance,
                f.goal_distance,
                f.min_mover_gap
                    .map_or("–".to_string(), |g| format!("{g:.3}")),
                match &f.oracle {
                    None => "–".to_string(),
                    Some(crate::oracle::Verdict::Solved { steps }) => {
                        format!("solved in {steps} (avoidable)")
                    }
                    Some(crate::oracle::Verdict::Unsolvable) => "unsolvable (unavoidable)".into(),
                    Some(crate::oracle::Verdict::OutOfBudget) => "out of budget".into(),
                }
            );
        }
        s
    }

    /// `failures.md`, `failures.json` and `failures.png` (failed paths on the map) in `dir`.
    ///
    /// # Errors
    /// A file cannot be written or drawn.
    pub fn write(
        &self,
        dir: &Path,
        title: &str,
        world: &str,
        trials: &[Trial],
    ) -> Result<(), String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let write = |name: &str, bytes: &[u8]| {
            crate::checkpoint::write_atomic(&dir.join(name), bytes)
                .map_err(|e| format!("{}: {e}", dir.join(name).display()))
        };
        write("failures.md", self.markdown(title).as_bytes())?;
        write(
            "failures.json",
            &serde_json::to_vec_pretty(self).map_err(|e| e.to_string())?,
        )?;
        let failed: Vec<Trial> = trials
            .iter()
            .filter(|t| t.result.outcome != Some(Outcome::Goal))
            .cloned()
            .collect();
        super::figures::trials_on_map(
            &dir.join("failures.png"),
            world,
            &format!(
                "{title}: the {} failed trials (red collision, orange timeout)",
                failed.len()
            ),
            &failed,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::oracle::{OracleTrial, Verdict};

    fn failure(index: u32) -> Failure {
        Failure {
            index,
            seed: 0,
            outcome: Outcome::Collision,
            steps: 1,
            position: [0.0; 2],
            goal: [1.0, 0.0],
            goal_distance: 1.0,
            speed: [0.0; 2],
            scan_min_range: 0.1,
            obstacle_distance: 1.0,
            with_mover: true,
            oracle: None,
            min_mover_gap: Some(0.02),
        }
    }

    #[test]
    fn each_failure_is_set_beside_the_oracles_verdict_on_its_trial() {
        let mut report = FailureReport {
            failures: vec![failure(1), failure(4), failure(6), failure(9)],
            ..Default::default()
        };
        let verdict = |index, verdict| OracleTrial {
            index,
            verdict,
            expanded: 0,
            plans: 1,
        };
        report.with_oracle(&[
            verdict(1, Verdict::Solved { steps: 80 }),
            verdict(4, Verdict::Unsolvable),
            verdict(5, Verdict::Solved { steps: 60 }),
            verdict(6, Verdict::OutOfBudget),
        ]);
        // Trial 9 has no verdict: unknown, as out of budget is.
        assert_eq!(report.against_oracle, Some([1, 1, 2]));
        assert_eq!(report.failures[1].oracle, Some(Verdict::Unsolvable));
        assert_eq!(report.failures[3].oracle, None);
        let text = report.markdown("t");
        assert!(text.contains("1 avoidable") && text.contains("1 unavoidable"));
        assert!(text.contains("solved in 80 (avoidable)"));
    }
}
