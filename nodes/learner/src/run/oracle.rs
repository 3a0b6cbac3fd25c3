//! The oracle: the ceiling of any policy among moving obstacles. It is told every mover's
//! future (sim_stub's movers are deterministic once an episode's phases are drawn: their
//! paths, speeds and jitter come from the episode's seed) and searches the robot's action
//! sequence in space and time with the simulator's own drive model, waiting allowed. It is
//! not deployable. A trial it cannot solve is unavoidable for every method, so the share of
//! the oracle's success a method reaches says how much of what it misses could be had.
//!
//! The search is a weighted A* over states `(pose, velocity, step)`: each edge is one
//! control period of one command, driven substep by substep exactly as sim_stub drives it
//! (acceleration limits, each wheel's limit, arcs in pieces), and refused where the robot
//! would touch anything in a substep or end the period inside the collision rule (the rule
//! the learner applies to the scan after each period). The heuristic is the shortest path
//! through free space at full speed, in control periods.

use std::collections::{BinaryHeap, HashSet};

use sim_stub::{
    DriveLimits, World,
    kinematics::{Pose2, Velocity, integrate},
    movers::{Movers, RobotDisc},
};

use crate::env::{FreeSpace, PathClearance};

/// A mover's travel is refused at a gap below this in a substep (sim_stub stops the robot at
/// contact, which its collision rule then sees), metres.
const CONTACT_MARGIN: f64 = 0.005;
/// Kept beyond the collision rule at the end of each period: the scan's beams sample a
/// surface 1° apart, so its nearest return can read a little short of the true gap, metres.
const RULE_MARGIN: f64 = 0.003;
/// Weights on the heuristic, tried in turn: 1 would be A* (the fewest periods); 2.5 finds a
/// plan in a few thousand nodes where 1.5 needs up to a hundred times more, then 1.25 looks
/// for a shorter one with the same budget.
const WEIGHTS: [f64; 2] = [2.5, 1.25];
/// Where movers are stepped for their future: a robot this far away is never yielded to.
const FAR: [f64; 2] = [1e9, 1e9];
/// sim_stub's arc pieces: a substep's turn is integrated in pieces of at most this, rad.
const MAX_TURN_PER_PIECE: f64 = 0.05;
/// Searches again against the movers' rollout beside the last plan, at most this often.
const REACT_ROUNDS: usize = 4;

/// `movers` stepped `total` substeps, beside the robot at `discs` (one per substep, then
/// [`FAR`]): each substep's movers, and the furthest each goes in one control period.
fn rollout(
    movers: &Movers,
    world: &World,
    substeps: &[f64],
    total: usize,
    discs: &[RobotDisc],
    radius: f64,
) -> (Vec<Movers>, Vec<f64>) {
    let mut future = Vec::with_capacity(total);
    let mut now = movers.clone();
    let far = RobotDisc {
        centre: FAR,
        radius,
        velocity: [0.0; 2],
    };
    for k in 0..total {
        let dt = substeps[k % substeps.len()];
        now.step(dt, world, discs.get(k).copied().unwrap_or(far));
        future.push(now.clone());
    }
    let per_period = substeps.len();
    let mut travel = vec![0.0f64; movers.iter().count()];
    let mut last: Vec<[f64; 2]> = movers.iter().map(|m| m.position()).collect();
    for snapshot in &future {
        for (i, m) in snapshot.iter().enumerate() {
            let p = m.position();
            let d = (p[0] - last[i][0]).hypot(p[1] - last[i][1]);
            travel[i] = travel[i].max(d * per_period as f64);
            last[i] = p;
        }
    }
    (future, travel)
}

/// How the search for one trial ended.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// A plan that reaches the goal in `steps` control periods.
    Solved { steps: u32 },
    /// Every state reachable within the step limit was searched: no method can reach the
    /// goal on this trial (up to the search's grid).
    Unsolvable,
    /// The search gave up at its node budget: unknown.
    OutOfBudget,
}

/// What the search knows: the static world, the movers' future, the drive, the rules.
pub struct Model<'a> {
    pub world: &'a World,
    /// Every mover after each substep of the episode (index 0: after the first).
    pub future: Vec<Movers>,
    /// The movers when the model's time starts, and whether any of them reacts to the robot
    /// (then `future` is their rollout beside the robot driving the last plan tried).
    start: Movers,
    reacts: bool,
    pub drive: DriveLimits,
    pub radius: f64,
    pub collision_distance: f64,
    pub goal: [f64; 2],
    pub goal_distance: f64,
    pub max_steps: u32,
    /// The substep durations of one control period, as sim_stub's `step` cuts it.
    pub substeps: Vec<f64>,
    /// The (v, ω) of each action.
    pub commands: Vec<(f64, f64)>,
    /// Static clearance on a fine grid, for a bound before the exact query.
    clearance: ClearanceGrid,
    /// The furthest each mover goes in one control period, metres.
    travel: Vec<f64>,
    heuristic: crate::env::DistanceField,
    period: f64,
}

/// The robot's state at the end of a control period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    pub pose: Pose2,
    pub velocity: Velocity,
    pub step: u32,
}

impl<'a> Model<'a> {
    /// The model of the episode that `movers` (at the episode's start) and the rest describe.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        world: &'a World,
        movers: &Movers,
        drive: DriveLimits,
        commands: Vec<(f64, f64)>,
        reward: &crate::env::RewardConfig,
        goal: [f64; 2],
        control_period: f64,
        physics_dt: f64,
    ) -> Self {
        let mut substeps = vec![];
        let mut left = control_period;
        while left > 1e-12 {
            let dt = left.min(physics_dt);
            substeps.push(dt);
            left -= dt;
        }
        let radius = world.spec.robot.radius;
        let reacts = movers
            .iter()
            .any(|m| m.spec.agent.as_ref().is_some_and(|a| a.sees_robot));
        let total = reward.max_steps as usize * substeps.len();
        let (future, travel) = rollout(movers, world, &substeps, total, &[], radius);
        let free = FreeSpace::new(
            world,
            PathClearance {
                blocked: reward.collision_distance,
                inflation: 0.0,
                weight: 0.0,
            },
        );
        Self {
            world,
            start: movers.clone(),
            reacts,
            future,
            drive,
            radius,
            collision_distance: reward.collision_distance,
            goal,
            goal_distance: reward.goal_distance,
            max_steps: reward.max_steps,
            substeps,
            commands,
            clearance: ClearanceGrid::new(world),
            travel,
            heuristic: free.field(goal),
            period: control_period,
        }
    }

    /// The state after one period of `command` from `from`, or `None` where the robot
    /// would touch anything or end the period inside the collision rule. Whether it ends
    /// at the goal is the second value (judged first, as the learner judges).
    pub fn advance(&self, from: &State, command: (f64, f64)) -> Option<(State, bool)> {
        self.advance_among(from, command, &self.near(from))
    }

    /// The movers that can come within the collision rule of the robot in the period from
    /// `from`: the others need no query in it.
    fn near(&self, from: &State) -> Vec<usize> {
        let k = from.step as usize * self.substeps.len();
        let Some(end) = self.future.get(k + self.substeps.len() - 1) else {
            return vec![];
        };
        let p = [from.pose.x, from.pose.y];
        let reach = self.collision_distance + RULE_MARGIN + self.drive.max_linear * self.period;
        end.iter()
            .enumerate()
            .filter(|(i, m)| m.distance_to(p) - self.travel[*i] < reach)
            .map(|(i, _)| i)
            .collect()
    }

    /// As [`Self::advance`], querying only the movers in `near`.
    fn advance_among(
        &self,
        from: &State,
        command: (f64, f64),
        near: &[usize],
    ) -> Option<(State, bool)> {
        let gap = |movers: &Movers, p: [f64; 2]| -> f64 {
            movers
                .iter()
                .enumerate()
                .filter(|(i, _)| near.contains(i))
                .map(|(_, m)| m.distance_to(p))
                .fold(f64::INFINITY, f64::min)
        };
        let target = Velocity {
            linear: command.0,
            angular: command.1,
        };
        let (mut pose, mut velocity) = (from.pose, from.velocity);
        let first = from.step as usize * self.substeps.len();
        for (k, &dt) in self.substeps.iter().enumerate() {
            let movers = self.future.get(first + k)?;
            // A mover turns back where it would touch the robot where it stands, and the
            // simulator counts that as the robot's contact.
            if gap(movers, [pose.x, pose.y]) < self.radius + CONTACT_MARGIN {
                return None;
            }
            (pose, velocity) = self.drive_substep(pose, velocity, target, dt);
            let at = [pose.x, pose.y];
            if self.static_gap(at, self.radius + CONTACT_MARGIN) < self.radius + CONTACT_MARGIN
                || gap(movers, at) < self.radius + CONTACT_MARGIN
            {
                return None;
            }
        }
        let at = [pose.x, pose.y];
        let next = State {
            pose,
            velocity,
            step: from.step + 1,
        };
        let to_goal = (self.goal[0] - at[0]).hypot(self.goal[1] - at[1]);
        if to_goal < self.goal_distance {
            return Some((next, true));
        }
        let rule = self.collision_distance + RULE_MARGIN;
        let movers = &self.future[first + self.substeps.len() - 1];
        if self.static_gap(at, rule) < rule || gap(movers, at) < rule {
            return None;
        }
        Some((next, false))
    }

    /// Distance from `p` to the static world, exact where the grid's bound is below `need`.
    fn static_gap(&self, p: [f64; 2], need: f64) -> f64 {
        let bound = self.clearance.lower_bound(p);
        if bound >= need {
            bound
        } else {
            self.world.distance_to_obstacles(p)
        }
    }

    /// Control periods to the goal at full speed along the shortest free path: a bound
    /// below the truth, up to the grid.
    fn periods_to_goal(&self, pose: &Pose2) -> f64 {
        let d = (self.heuristic.at([pose.x, pose.y]) - self.goal_distance).max(0.0);
        d / (self.drive.max_linear * self.period)
    }

    /// An action sequence to the goal from `start` within `budget` node expansions a search,
    /// and the nodes expanded. Where movers react to the robot their future depends on the
    /// plan: the movers are rolled out beside the robot driving the plan found, and the
    /// search runs again against that future, until a plan is safe among the movers it
    /// itself makes (then it is exact: the simulator is deterministic) or
    /// [`REACT_ROUNDS`] have passed (then the last plan stands, and the executor replans
    /// where the movers leave the rollout).
    pub fn search(&mut self, start: State, budget: usize) -> (Verdict, Vec<usize>, usize) {
        let (mut verdict, mut plan, mut expanded) = self.search_fixed(start, budget);
        if !self.reacts {
            return (verdict, plan, expanded);
        }
        for _ in 0..REACT_ROUNDS {
            if !matches!(verdict, Verdict::Solved { .. }) {
                break;
            }
            self.react_to(start, &plan);
            if self.drives(start, &plan) {
                break;
            }
            let n;
            (verdict, plan, n) = self.search_fixed(start, budget);
            expanded += n;
        }
        (verdict, plan, expanded)
    }

    /// The movers' future rolled out again beside the robot driving `plan` from `start`
    /// (the robot as far away as never to matter after the plan's end).
    fn react_to(&mut self, start: State, plan: &[usize]) {
        let mut discs = Vec::with_capacity(plan.len() * self.substeps.len());
        let target = |a: usize| Velocity {
            linear: self.commands[a].0,
            angular: self.commands[a].1,
        };
        let (mut pose, mut velocity) = (start.pose, start.velocity);
        for &a in plan {
            for &dt in &self.substeps {
                // The movers of a substep step before the robot, seeing it where it stands.
                let (c, s) = (pose.yaw.cos(), pose.yaw.sin());
                discs.push(RobotDisc {
                    centre: [pose.x, pose.y],
                    radius: self.radius,
                    velocity: [velocity.linear * c, velocity.linear * s],
                });
                (pose, velocity) = self.drive_substep(pose, velocity, target(a), dt);
            }
        }
        let total = self.max_steps as usize * self.substeps.len();
        (self.future, self.travel) = rollout(
            &self.start,
            self.world,
            &self.substeps,
            total,
            &discs,
            self.radius,
        );
    }

    /// Whether `plan` from `start` reaches the goal safely against the current future.
    fn drives(&self, start: State, plan: &[usize]) -> bool {
        let mut s = start;
        for (k, &a) in plan.iter().enumerate() {
            match self.advance(&s, self.commands[a]) {
                Some((next, goal)) => {
                    if goal {
                        return k + 1 == plan.len();
                    }
                    s = next;
                }
                None => return false,
            }
        }
        false
    }

    /// One substep of sim_stub's drive: accelerate, then integrate in arc pieces.
    fn drive_substep(
        &self,
        mut pose: Pose2,
        velocity: Velocity,
        target: Velocity,
        dt: f64,
    ) -> (Pose2, Velocity) {
        let velocity = self.drive.accelerate(velocity, target, dt);
        let pieces = ((velocity.angular * dt).abs() / MAX_TURN_PER_PIECE)
            .ceil()
            .max(1.0) as u32;
        let piece = dt / f64::from(pieces);
        for _ in 0..pieces {
            pose = integrate(pose, velocity, piece);
        }
        (pose, velocity)
    }

    /// The shortest of a greedy search and a closer-to-optimal one against the current
    /// future, each within `budget` node expansions; the nodes expanded.
    fn search_fixed(&self, start: State, budget: usize) -> (Verdict, Vec<usize>, usize) {
        let mut best: Option<(Verdict, Vec<usize>)> = None;
        let mut expanded = 0;
        for weight in WEIGHTS {
            let (verdict, plan, n) = self.weighted(start, budget, weight);
            expanded += n;
            match verdict {
                Verdict::Solved { .. } => {
                    if best.as_ref().is_none_or(|(_, p)| plan.len() < p.len()) {
                        best = Some((verdict, plan));
                    }
                }
                // Exhausted: nothing to find with another weight either.
                Verdict::Unsolvable => return (verdict, plan, expanded),
                Verdict::OutOfBudget => {}
            }
            if best.is_none() {
                // The greedy search found nothing in its budget: a less greedy one won't.
                return (Verdict::OutOfBudget, vec![], expanded);
            }
        }
        let (verdict, plan) = best.expect("solved above");
        (verdict, plan, expanded)
    }

    /// Weighted A* (`f = g + weight · h`) within `budget` node expansions.
    fn weighted(&self, start: State, budget: usize, weight: f64) -> (Verdict, Vec<usize>, usize) {
        struct Node {
            state: State,
            parent: usize,
            action: usize,
        }
        #[derive(PartialEq)]
        struct Open(f64, u32, usize);
        impl Eq for Open {}
        impl PartialOrd for Open {
            fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
                Some(self.cmp(other))
            }
        }
        impl Ord for Open {
            fn cmp(&self, other: &Self) -> std::cmp::Ordering {
                // Smallest f first; among equals, the deepest (nearest the goal).
                other.0.total_cmp(&self.0).then(self.1.cmp(&other.1))
            }
        }
        let mut nodes = vec![Node {
            state: start,
            parent: usize::MAX,
            action: 0,
        }];
        let mut open = BinaryHeap::new();
        open.push(Open(
            weight * self.periods_to_goal(&start.pose),
            start.step,
            0,
        ));
        let mut seen = HashSet::new();
        seen.insert(key(&start));
        let mut expanded = 0;
        while let Some(Open(_, _, id)) = open.pop() {
            if expanded >= budget {
                return (Verdict::OutOfBudget, vec![], expanded);
            }
            expanded += 1;
            let from = nodes[id].state;
            if from.step >= self.max_steps {
                continue;
            }
            let near = self.near(&from);
            for (a, &command) in self.commands.iter().enumerate() {
                let Some((next, goal)) = self.advance_among(&from, command, &near) else {
                    continue;
                };
                nodes.push(Node {
                    state: next,
                    parent: id,
                    action: a,
                });
                let child = nodes.len() - 1;
                if goal {
                    let mut actions = vec![];
                    let mut at = child;
                    while at != 0 {
                        actions.push(nodes[at].action);
                        at = nodes[at].parent;
                    }
                    actions.reverse();
                    let steps = actions.len() as u32;
                    return (Verdict::Solved { steps }, actions, expanded);
                }
                if !seen.insert(key(&next)) {
                    nodes.pop();
                    continue;
                }
                let g = f64::from(next.step - start.step);
                open.push(Open(
                    g + weight * self.periods_to_goal(&next.pose),
                    next.step,
                    child,
                ));
            }
        }
        (Verdict::Unsolvable, vec![], expanded)
    }
}

/// The search's grid over states: 2 cm, 5°, 0.02 m/s, 0.1 rad/s, and the step.
fn key(s: &State) -> (i32, i32, i32, i32, i32, u32) {
    let yaw = (s.pose.yaw / (5f64).to_radians()).round() as i32;
    (
        (s.pose.x / 0.02).round() as i32,
        (s.pose.y / 0.02).round() as i32,
        yaw.rem_euclid(72),
        (s.velocity.linear / 0.02).round() as i32,
        (s.velocity.angular / 0.1).round() as i32,
        s.step,
    )
}

/// Distance to the static world at the centres of a 2 cm grid.
struct ClearanceGrid {
    min: [f64; 2],
    size: [usize; 2],
    distance: Vec<f64>,
}

const CELL: f64 = 0.02;

impl ClearanceGrid {
    fn new(world: &World) -> Self {
        let b = world.spec.bounds;
        let size = [
            ((b.max[0] - b.min[0]) / CELL).ceil() as usize,
            ((b.max[1] - b.min[1]) / CELL).ceil() as usize,
        ];
        let mut distance = Vec::with_capacity(size[0] * size[1]);
        for j in 0..size[1] {
            for i in 0..size[0] {
                let p = [
                    b.min[0] + (i as f64 + 0.5) * CELL,
                    b.min[1] + (j as f64 + 0.5) * CELL,
                ];
                distance.push(world.distance_to_obstacles(p));
            }
        }
        Self {
            min: b.min,
            size,
            distance,
        }
    }

    /// A distance no greater than the true one (0 outside the grid).
    fn lower_bound(&self, p: [f64; 2]) -> f64 {
        let i = ((p[0] - self.min[0]) / CELL).floor();
        let j = ((p[1] - self.min[1]) / CELL).floor();
        if i < 0.0 || j < 0.0 || i as usize >= self.size[0] || j as usize >= self.size[1] {
            return 0.0;
        }
        // The distance function is 1-Lipschitz: within half a cell's diagonal of the centre.
        self.distance[j as usize * self.size[0] + i as usize]
            - CELL * std::f64::consts::FRAC_1_SQRT_2
    }
}

/// The oracle's actions: the policy's table with standing still and turning on the spot
/// added (waiting is what a policy among movers most often lacks).
pub fn actions(table: &crate::env::ActionTable) -> crate::env::ActionTable {
    let mut t = table.clone();
    if !t.linear.contains(&0.0) {
        t.linear.insert(0, 0.0);
    }
    if !t.angular.contains(&0.0) {
        t.angular.push(0.0);
    }
    t.stop = true;
    t
}

/// One trial's verdict beside its result.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OracleTrial {
    pub index: u32,
    pub verdict: Verdict,
    /// Search nodes expanded, summed over the trial's plans.
    pub expanded: usize,
    /// Plans made (more than one where the executed steps left the predicted states).
    pub plans: u32,
}

/// Replan when the robot is this far from where the plan put it, metres.
const DRIFT: f64 = 0.01;

/// The oracle on `trials` pairs of `seed` in-process, exactly as [`crate::eval::evaluate`]
/// runs a policy: the plan's actions are driven in the simulator and judged by the same
/// rules, so its row is the ceiling of any policy's on the same trials.
///
/// # Errors
/// The transport failed.
pub fn evaluate(
    config: &crate::config::TrainConfig,
    env: &mut crate::transport::InProc,
    trials: u32,
    seed: u64,
    record_paths: u32,
    budget: usize,
) -> Result<
    (
        crate::eval::EvalSummary,
        Vec<crate::eval::Trial>,
        Vec<OracleTrial>,
    ),
    crate::rollout::RolloutError,
> {
    use crate::{
        env::StepJudge,
        eval::{Trial, summarize, trial_seed},
        rollout::{EpisodeSpec, Running},
    };
    let table = actions(&config.actions);
    let commands: Vec<(f64, f64)> = table.commands().collect();
    let judge = StepJudge {
        config: config.reward.clone(),
    };
    let route = crate::run::planner::RoutePlanner::new(config)
        .map_err(crate::rollout::RolloutError::Map)?;
    let mut ignore =
        |_: crate::replay::Transition| -> Result<(), crate::optim::OptimError> { Ok(()) };
    let (mut all, mut verdicts) = (vec![], vec![]);
    for index in 0..trials {
        let spec = EpisodeSpec::one_step(config, &table, &judge, &route, index < record_paths);
        let s = trial_seed(seed, index);
        let mut running = Running::start(env, &spec, index, s, None)?;
        let goal = running.goal();
        let (mut plan, mut predicted, mut verdict) = (vec![], vec![], Verdict::Unsolvable);
        // Where the plan put the robot and the movers now (None before the first step).
        let mut expected: Option<(State, Vec<[f64; 2]>)> = None;
        let (mut expanded, mut plans, mut step) = (0, 0u32, 0u32);
        let result = loop {
            let sim = env.simulator();
            let here = State {
                pose: sim.pose(),
                velocity: sim.velocity(),
                step: 0,
            };
            let off = expected.as_ref().is_some_and(|(p, movers)| {
                (p.pose.x - here.pose.x).hypot(p.pose.y - here.pose.y) > DRIFT
                    || sim.movers().iter().zip(movers).any(|(m, q)| {
                        (m.position()[0] - q[0]).hypot(m.position()[1] - q[1]) > DRIFT
                    })
            });
            // Plan at the start, and again where the robot left the plan's states; a
            // search that found nothing is not repeated (standing still is all there is).
            if plans == 0 || (off && !plan.is_empty()) {
                let world = sim.world();
                let mut model = Model::new(
                    world,
                    sim.movers(),
                    world.spec.robot.limits.clone(),
                    commands.clone(),
                    &config.reward,
                    [goal.x, goal.y],
                    config.control_period,
                    sim.physics_dt(),
                );
                // The model's time starts now: the movers' future from their state now.
                model.max_steps = config.reward.max_steps.saturating_sub(step);
                let start = here;
                let (v, actions, n) = model.search(start, budget);
                expanded += n;
                plans += 1;
                if plans == 1 || matches!(v, Verdict::Solved { .. }) {
                    verdict = v;
                }
                predicted.clear();
                let mut s = start;
                let per_period = model.substeps.len();
                for &a in &actions {
                    if let Some((next, _)) = model.advance(&s, commands[a]) {
                        let movers = &model.future[next.step as usize * per_period - 1];
                        predicted.push((next, movers.iter().map(|m| m.position()).collect()));
                        s = next;
                    }
                }
                plan = actions;
                plan.reverse();
                predicted.reverse();
            }
            // No plan: stand still until the episode ends (what else is there).
            let action = plan.pop().unwrap_or_else(|| {
                commands
                    .iter()
                    .position(|&c| c == (0.0, 0.0))
                    .expect("the oracle's table stands still")
            });
            expected = predicted.pop();
            step += 1;
            if let Some(result) = running.step(env, &spec, action as i64, &mut ignore)? {
                break result;
            }
        };
        verdicts.push(OracleTrial {
            index,
            verdict,
            expanded,
            plans,
        });
        all.push(Trial {
            index,
            seed: s,
            result,
        });
    }
    Ok((summarize(&all, seed, &config.world), all, verdicts))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Profile, TrainConfig};

    #[test]
    fn the_oracle_reaches_every_goal_a_star_and_dwa_reaches_and_drives_its_plan_exactly() {
        let mut config = TrainConfig::profile(Profile::Tuned);
        config.world = "paper:movers=4".into();
        let (trials, seed) = (8, 20261225);
        let mut env = config.inproc().unwrap();
        let radius = env.simulator().world().spec.robot.radius;
        let (_, oracle, verdicts) = evaluate(&config, &mut env, trials, seed, 0, 200_000).unwrap();
        let mut env = config.inproc().unwrap();
        let (_, classical) = crate::baseline::evaluate(
            |env: &crate::transport::InProc| env.simulator().world(),
            &config,
            &mut env,
            trials,
            seed,
            0,
            crate::baseline::Knowledge::Map,
        )
        .unwrap();
        let goal = |t: &crate::eval::Trial| t.result.outcome == Some(crate::env::Outcome::Goal);
        // The ceiling: where A* + DWA gets through, so does the oracle.
        for (o, c) in oracle.iter().zip(&classical) {
            assert!(
                !goal(c) || goal(o),
                "trial {}: A* + DWA reached, the oracle not",
                c.index
            );
        }
        assert!(
            oracle.iter().filter(|t| goal(t)).count()
                > classical.iter().filter(|t| goal(t)).count()
        );
        for (t, v) in oracle.iter().zip(&verdicts) {
            if let Verdict::Solved { steps } = v.verdict {
                // The model is sim_stub's drive and movers: one plan, driven step for step.
                assert!(
                    goal(t),
                    "trial {}: solved but {:?}",
                    t.index,
                    t.result.outcome
                );
                assert_eq!((v.plans, t.result.steps), (1, steps), "trial {}", t.index);
                // Measured by the simulator's truth after each step, as for every method.
                let gap = t.result.min_mover_gap.unwrap();
                let rule = config.reward.collision_distance - radius;
                assert!(gap >= rule, "trial {}: {gap}", t.index);
            }
            let discomfort = t.result.discomfort.unwrap();
            assert!((0.0..=1.0).contains(&discomfort));
        }
        // A* + DWA's collisions with movers come within the rule's 2.5 cm of one.
        assert!(
            classical
                .iter()
                .any(|t| t.result.min_mover_gap.unwrap() < 0.025)
        );
        // With no movers there is nothing to measure.
        let mut still = config.clone();
        still.world = "paper".into();
        let mut env = still.inproc().unwrap();
        let (_, static_trials, _) = evaluate(&still, &mut env, 1, seed, 0, 10_000).unwrap();
        assert_eq!(static_trials[0].result.min_mover_gap, None);
        assert_eq!(static_trials[0].result.discomfort, None);
    }

    /// A dead-end corridor 0.3 m wide, the robot at its closed end, a mover as wide as the
    /// corridor coming down it: nothing the robot does avoids it.
    #[test]
    fn a_mover_filling_a_dead_end_makes_the_trial_unsolvable_and_one_passing_by_does_not() {
        let world = |path: &str| {
            let text = format!(
                "name: dead_end\nbounds: {{min: [0, 0], max: [3, 1.5]}}\nwalls:\n  - polyline: [[0, 0], [3, 0], [3, 1.5], [0, 1.5], [0, 0]]\n\
                 \x20 - segment: [[0, 0.35], [2.5, 0.35]]\n  - segment: [[0, 0.65], [2.5, 0.65]]\n\
                 movers:\n  - {{circle: {{radius: 0.12}}, path: {path}, speed: 0.5}}\n"
            );
            World::new(sim_stub::world::WorldSpec::from_yaml(&text, "dead_end.yaml").unwrap())
                .unwrap()
        };
        let config = TrainConfig::profile(Profile::Tuned);
        let commands: Vec<(f64, f64)> = actions(&config.actions).commands().collect();
        let start = State {
            pose: Pose2 {
                x: 0.25,
                y: 0.5,
                yaw: 0.0,
            },
            velocity: Velocity::default(),
            step: 0,
        };
        let verdict = |w: &World, goal: [f64; 2]| {
            let mut model = Model::new(
                w,
                &Movers::new(w),
                w.spec.robot.limits.clone(),
                commands.clone(),
                &config.reward,
                goal,
                config.control_period,
                0.02,
            );
            model.search(start, 100_000).0
        };
        let trapped = world("[[1.0, 0.5], [0.2, 0.5]]");
        assert_eq!(verdict(&trapped, [2.8, 1.0]), Verdict::Unsolvable);
        // The same mover walking the open room above the corridor: the robot drives out.
        let passing = world("[[0.3, 1.1], [2.8, 1.1]]");
        assert!(matches!(
            verdict(&passing, [2.8, 0.5]),
            Verdict::Solved { .. }
        ));
    }

    /// Head-on in a room: an agent walks from the goal's side toward the robot's start.
    /// Seeing the robot, it steps aside: the oracle plans against that reaction (its plan
    /// is safe among the movers it makes) and drives it exactly.
    #[test]
    fn the_oracle_plans_against_agents_reacting_to_its_own_plan() {
        let path = std::env::temp_dir().join(format!("pernav-head-on-{}.yaml", std::process::id()));
        std::fs::write(
            &path,
            "name: head_on\nbounds: {min: [0, 0], max: [4, 3]}\nwalls:\n  - polyline: [[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]\n\
             start_region: {min: [0.4, 1.45], max: [0.6, 1.55]}\ngoal_region: {min: [3.4, 1.45], max: [3.6, 1.55]}\n\
             episode: {min_separation: 1.0, clearance: 0.1, start_yaw: [0, 0]}\n\
             movers:\n  - {circle: {radius: 0.15}, speed: 0.25, agent: {start: [2.6, 1.5], region: {min: [0.3, 1.3], max: [0.7, 1.7]}}}\n",
        )
        .unwrap();
        let mut config = TrainConfig::profile(Profile::Tuned);
        config.world = path.display().to_string();
        let mut env = config.inproc().unwrap();
        let (_, trials, verdicts) = evaluate(&config, &mut env, 3, 5, 0, 200_000).unwrap();
        for (t, v) in trials.iter().zip(&verdicts) {
            let Verdict::Solved { steps } = v.verdict else {
                panic!("trial {}: {:?}", t.index, v.verdict);
            };
            assert_eq!(t.result.outcome, Some(crate::env::Outcome::Goal));
            assert_eq!((v.plans, t.result.steps), (1, steps), "trial {}", t.index);
        }
        // The plan's movers are not the movers of a robot far away: the agent reacted.
        let rate = 1.0 / env.simulator().physics_dt();
        let mut sim =
            sim_stub::Simulator::new(World::load(&config.world).unwrap(), 0, rate).unwrap();
        std::fs::remove_file(&path).unwrap();
        let episode = sim.reset_episode_random(Some(5)).unwrap();
        let table = actions(&config.actions);
        let mut model = Model::new(
            sim.world(),
            sim.movers(),
            sim.world().spec.robot.limits.clone(),
            table.commands().collect(),
            &config.reward,
            episode.goal,
            config.control_period,
            sim.physics_dt(),
        );
        let positions = |m: &Model| -> Vec<[f64; 2]> {
            m.future
                .iter()
                .map(|f| f.iter().next().unwrap().position())
                .collect()
        };
        let alone = positions(&model);
        let start = State {
            pose: episode.start,
            velocity: Velocity::default(),
            step: 0,
        };
        let (verdict, plan, _) = model.search(start, 200_000);
        assert!(matches!(verdict, Verdict::Solved { .. }));
        assert!(model.drives(start, &plan));
        let beside = positions(&model);
        let apart = alone
            .iter()
            .zip(&beside)
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
            .fold(0.0, f64::max);
        assert!(apart > 0.05, "the agent walked {apart} m off its lone path");
    }
}
