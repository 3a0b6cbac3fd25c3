//! The social force model of Helbing & Molnár (1995), "Social force model for pedestrian
//! dynamics", Phys. Rev. E 51, 4282, with the parameters of that paper as the `socialforce`
//! package (Kreiss, used by CrowdNav's baselines) keeps them. An agent's acceleration is
//!
//!   dv/dt = (v0·e − v)/τ + Σ_b w(e, −f_ab)·f_ab + Σ_B f_aB,
//!
//! the pull toward its goal (e: the unit vector to it, v0: its preferred speed) plus the
//! push of every other mover `b` and of the nearest wall or obstacle `B`:
//!
//!   f_ab = −∇ V0·exp(−b/σ),  2b = √((|r| + |r − v_b·Δt|)² − (|v_b|·Δt)²),  r = r_a − r_b
//!   f_aB = −∇ U0·exp(−|r_aB|/R)
//!
//! (b: the semi-minor axis of the ellipse the other's next step sweeps), weighted by `C`
//! where the other is outside the field of view of half-angle `PHI`, and the speed capped at
//! `MAX_SPEED_FACTOR`·v0.
//!
//! Two departures, both for scale. The parameters are fitted to pedestrians walking at
//! [`PEDESTRIAN_SPEED`]; our movers walk at 0.1–0.3 m/s beside a robot of 0.22 m/s. An agent
//! of preferred speed v0 runs the same model slowed by k = v0 / [`PEDESTRIAN_SPEED`]: τ/k
//! and forces × k², which walks the very paths a pedestrian would, k times slower. And the
//! push between movers is measured between their surfaces, not their centres (our movers
//! are discs and boxes of 0.1–0.4 m, the paper's pedestrians points); a wall's is measured
//! from the agent's centre, as in the paper.

/// The preferred speed the parameters are fitted to (Helbing & Molnár's mean), m/s.
pub const PEDESTRIAN_SPEED: f64 = 1.34;
/// Relaxation time toward the preferred velocity, s.
pub const TAU: f64 = 0.5;
/// Strength and range of the push between movers, m²/s² and m.
pub const V0: f64 = 2.1;
pub const SIGMA: f64 = 0.3;
/// The look-ahead of the other's step in the ellipse, s.
pub const DELTA_T: f64 = 0.4;
/// Strength and range of the push of walls and obstacles, m²/s² and m.
pub const U0: f64 = 10.0;
pub const R: f64 = 0.2;
/// Half-angle of the field of view, rad (100°), and the weight of what lies outside it.
pub const PHI: f64 = 100.0 * std::f64::consts::PI / 180.0;
pub const C: f64 = 0.5;
/// The most an agent exceeds its preferred speed by (as a factor).
pub const MAX_SPEED_FACTOR: f64 = 1.3;
/// Smallest surface gap used in a force: touching movers push hard but finitely, metres.
const MIN_GAP: f64 = 0.01;
/// Beyond these gaps a push is below 1 % of its strength: skipped, metres.
pub const MOVER_RANGE: f64 = 5.0 * SIGMA;
pub const WALL_RANGE: f64 = 5.0 * R;

type V2 = [f64; 2];

fn norm(a: V2) -> f64 {
    a[0].hypot(a[1])
}

/// Another mover as agent `a` feels it: `offset` points from it to `a` with the length of
/// the gap between their surfaces, `velocity` is its own.
#[derive(Clone, Copy, Debug)]
pub struct Neighbour {
    pub offset: V2,
    pub velocity: V2,
}

/// The semi-minor axis `b` of the ellipse for `r` against a step `s` of the other.
fn semi_minor(r: V2, s: V2) -> f64 {
    let (nr, ns) = (norm(r), norm(s));
    let nrs = norm([r[0] - s[0], r[1] - s[1]]);
    0.5 * ((nr + nrs).powi(2) - ns * ns).max(0.0).sqrt()
}

/// f_ab: the push of `n` on an agent heading `e`, field of view applied.
pub fn mover_push(n: &Neighbour, e: V2) -> V2 {
    let r = if norm(n.offset) < MIN_GAP {
        let k = MIN_GAP / norm(n.offset).max(1e-12);
        [n.offset[0] * k, n.offset[1] * k]
    } else {
        n.offset
    };
    let step = [n.velocity[0] * DELTA_T, n.velocity[1] * DELTA_T];
    let potential = |r: V2| V0 * (-semi_minor(r, step) / SIGMA).exp();
    // −∇V by central differences (the ellipse's gradient has no tidy closed form).
    let h = 1e-5;
    let f = [
        -(potential([r[0] + h, r[1]]) - potential([r[0] - h, r[1]])) / (2.0 * h),
        -(potential([r[0], r[1] + h]) - potential([r[0], r[1] - h])) / (2.0 * h),
    ];
    // In view where the other lies within PHI of the heading: −r points at it.
    let to_other = [-r[0], -r[1]];
    let in_view = e[0] * to_other[0] + e[1] * to_other[1] >= norm(to_other) * PHI.cos();
    let w = if in_view { 1.0 } else { C };
    [w * f[0], w * f[1]]
}

/// f_aB: the push of a wall or obstacle whose nearest surface point lies `offset` from the
/// agent's centre (pointing from the wall to the agent).
pub fn wall_push(offset: V2) -> V2 {
    let d = norm(offset).max(MIN_GAP);
    let magnitude = U0 / R * (-d / R).exp();
    let n = norm(offset).max(1e-12);
    [magnitude * offset[0] / n, magnitude * offset[1] / n]
}

/// The agent's velocity after `dt`: the three forces summed at the agent's scale, the speed
/// capped (a preferred speed of 0 stands still).
pub fn step_velocity(
    velocity: V2,
    to_goal: V2,
    preferred_speed: f64,
    neighbours: &[Neighbour],
    walls: &[V2],
    dt: f64,
) -> V2 {
    if preferred_speed <= 0.0 {
        return [0.0; 2];
    }
    let k = preferred_speed / PEDESTRIAN_SPEED;
    let (tau, scale) = (TAU / k, k * k);
    let d = norm(to_goal);
    let e = if d > 1e-9 {
        [to_goal[0] / d, to_goal[1] / d]
    } else {
        [0.0, 0.0]
    };
    let mut f = [
        (preferred_speed * e[0] - velocity[0]) / tau,
        (preferred_speed * e[1] - velocity[1]) / tau,
    ];
    for n in neighbours {
        let p = mover_push(n, e);
        f = [f[0] + scale * p[0], f[1] + scale * p[1]];
    }
    for &w in walls {
        let p = wall_push(w);
        f = [f[0] + scale * p[0], f[1] + scale * p[1]];
    }
    let mut v = [velocity[0] + f[0] * dt, velocity[1] + f[1] * dt];
    let cap = MAX_SPEED_FACTOR * preferred_speed;
    let speed = norm(v);
    if speed > cap {
        v = [v[0] * cap / speed, v[1] * cap / speed];
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_agent_alone_relaxes_to_its_preferred_velocity_toward_its_goal() {
        // At 0.67 m/s (k = 0.5) τ is 1 s: after 4 s within 2 % of it along (0.6, 0.8).
        let mut v = [0.0, 0.0];
        for _ in 0..200 {
            v = step_velocity(v, [3.0, 4.0], 0.67, &[], &[], 0.02);
        }
        assert!(
            (v[0] - 0.402).abs() < 0.01 && (v[1] - 0.536).abs() < 0.01,
            "{v:?}"
        );
        assert_eq!(
            step_velocity([0.1, 0.0], [1.0, 0.0], 0.0, &[], &[], 0.1),
            [0.0; 2]
        );
    }

    #[test]
    fn a_slower_agent_walks_the_same_path_slower() {
        // Pass a still mover ahead, slightly off the line: the path at 1.34 m/s and at
        // 0.335 m/s (k = 1/4) with four times the time steps agree.
        let path = |speed: f64, dt: f64, steps: usize| {
            let (mut p, mut v) = ([0.0, 0.0], [0.0, 0.0]);
            let mut out = vec![];
            for i in 0..steps {
                let other = [2.0, 0.05];
                let n = Neighbour {
                    offset: [p[0] - other[0], p[1] - other[1]],
                    velocity: [0.0, 0.0],
                };
                v = step_velocity(v, [4.0 - p[0], -p[1]], speed, &[n], &[], dt);
                p = [p[0] + v[0] * dt, p[1] + v[1] * dt];
                if i % (steps / 10) == steps / 10 - 1 {
                    out.push(p);
                }
            }
            out
        };
        let fast = path(1.34, 0.01, 400);
        let slow = path(0.335, 0.04, 400);
        for (a, b) in fast.iter().zip(&slow) {
            assert!(norm([a[0] - b[0], a[1] - b[1]]) < 1e-6, "{a:?} {b:?}");
        }
        // And it did step aside of the mover.
        assert!(fast.iter().any(|p| p[1] < -0.05), "{fast:?}");
    }

    #[test]
    fn pushes_point_away_and_fade_with_the_gap() {
        // A still mover 0.2 m ahead (it lies at −x from the agent's view: offset +x).
        let near = mover_push(
            &Neighbour {
                offset: [0.2, 0.0],
                velocity: [0.0, 0.0],
            },
            [-1.0, 0.0],
        );
        let far = mover_push(
            &Neighbour {
                offset: [0.6, 0.0],
                velocity: [0.0, 0.0],
            },
            [-1.0, 0.0],
        );
        assert!(near[0] > far[0] && far[0] > 0.0, "{near:?} {far:?}");
        assert!(near[1].abs() < 1e-6);
        // For a point mover at rest b = |r|: |f| = V0/σ·exp(−|r|/σ).
        let expected = V0 / SIGMA * (-0.2f64 / SIGMA).exp();
        assert!((near[0] - expected).abs() < 1e-4, "{near:?} vs {expected}");
        // Behind the agent: weighted by C.
        let behind = mover_push(
            &Neighbour {
                offset: [0.2, 0.0],
                velocity: [0.0, 0.0],
            },
            [1.0, 0.0],
        );
        assert!((behind[0] - C * near[0]).abs() < 1e-9);
        let wall = wall_push([0.0, 0.1]);
        assert!(wall[0].abs() < 1e-12 && (wall[1] - U0 / R * (-0.5f64).exp()).abs() < 1e-9);
    }

    #[test]
    fn the_speed_never_exceeds_the_cap() {
        let n = Neighbour {
            offset: [0.0, 0.001],
            velocity: [0.0, -1.0],
        };
        let v = step_velocity([0.0, 0.0], [0.0, 1.0], 0.3, &[n], &[], 0.5);
        assert!(norm(v) <= MAX_SPEED_FACTOR * 0.3 + 1e-12, "{v:?}");
    }
}
