//! N worlds stepped in one call, for Gymnasium's `VectorEnv`: Python hands over N actions
//! and gets N observations back, with no Python loop between; the worlds are split over
//! threads when there are enough of them to pay for it.

use super::{GymEnv, GymError, Step};
use crate::{config::Profile, env::Outcome};

/// What a world whose episode ended does on the next call (Gymnasium's `AutoresetMode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Autoreset {
    /// The step after the end resets the world and ignores its action (Gymnasium's default).
    NextStep,
    /// The ending step resets at once; the last observation goes in `final_observation`.
    SameStep,
}

/// One world's part of a vector step.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldStep {
    pub step: Step,
    /// Same-step autoreset: the observation the episode ended on.
    pub final_observation: Option<Vec<f32>>,
    /// The episode seed of the episode this call started, if it started one.
    pub episode_seed: Option<u64>,
    /// The shield's mask after the step ([`GymEnv::action_mask`]), when asked for: computed
    /// on the world's own thread, since it costs a fifth of a step.
    pub action_mask: Option<Vec<bool>>,
}

/// Worlds per thread below which one thread steps them all (a spawn costs about as much
/// as stepping a few worlds).
const WORLDS_PER_THREAD: usize = 8;

/// `n` copies of [`GymEnv`], each with its own stream of episode seeds.
pub struct GymVectorEnv {
    worlds: Vec<GymEnv>,
    /// World i's episode ended; with [`Autoreset::NextStep`] its next step resets it.
    ended: Vec<bool>,
    autoreset: Autoreset,
    threads: usize,
    masks: bool,
}

impl GymVectorEnv {
    /// `n` worlds as [`GymEnv::new`] makes one; `threads` 0 means one per core; `masks`:
    /// each step also gives each world's shield mask.
    ///
    /// # Errors
    /// `n` is 0, or [`GymEnv::new`] refused the parameters.
    pub fn new(
        profile: Profile,
        params: &[(String, String)],
        n: usize,
        autoreset: Autoreset,
        threads: usize,
        masks: bool,
    ) -> Result<Self, GymError> {
        if n == 0 {
            return Err(GymError::Config("num_envs: 0 is not at least 1".into()));
        }
        let worlds = (0..n)
            .map(|_| GymEnv::new(profile, params))
            .collect::<Result<Vec<_>, _>>()?;
        let threads = if threads == 0 {
            std::thread::available_parallelism().map_or(1, usize::from)
        } else {
            threads
        };
        Ok(Self {
            ended: vec![false; n],
            worlds,
            autoreset,
            threads,
            masks,
        })
    }

    pub fn len(&self) -> usize {
        self.worlds.len()
    }

    pub fn is_empty(&self) -> bool {
        self.worlds.is_empty()
    }

    pub fn world(&self, i: usize) -> &GymEnv {
        &self.worlds[i]
    }

    /// Starts a new episode in every world; with `seed` s, world i's stream restarts at
    /// s + i (as Gymnasium seeds a vector of environments). Returns each world's first
    /// observation and episode seed.
    ///
    /// # Errors
    /// A world had no valid episode for its seed (the world is named).
    pub fn reset(&mut self, seed: Option<u64>) -> Result<Vec<(Vec<f32>, u64)>, GymError> {
        let mut out = Vec::with_capacity(self.len());
        for (i, world) in self.worlds.iter_mut().enumerate() {
            if let Some(s) = seed {
                world.seed(s.wrapping_add(i as u64));
            }
            let episode_seed = world.next_episode_seed();
            let obs = world.reset(episode_seed).map_err(|e| in_world(i, e))?;
            out.push((obs, episode_seed));
        }
        self.ended.fill(false);
        Ok(out)
    }

    /// Takes `actions[i]` in world i, all worlds in one call.
    ///
    /// # Errors
    /// Not one action per world, an action outside the table (then no world moves), or a
    /// step before `reset` (the world is named).
    pub fn step(&mut self, actions: &[i64]) -> Result<Vec<WorldStep>, GymError> {
        if actions.len() != self.len() {
            return Err(GymError::Config(format!(
                "actions: {} given for {} worlds",
                actions.len(),
                self.len()
            )));
        }
        // Every action checked before any world moves: a bad one leaves them all as they were.
        let n = self.worlds[0].actions();
        if let Some((i, &action)) = actions
            .iter()
            .enumerate()
            .find(|(_, a)| !(0..n as i64).contains(a))
        {
            return Err(in_world(i, GymError::Action { action, actions: n }));
        }
        let (autoreset, masks) = (self.autoreset, self.masks);
        let chunk = self.len().div_ceil(
            self.threads
                .min(self.len().div_ceil(WORLDS_PER_THREAD))
                .max(1),
        );
        let one_thread = chunk >= self.len();
        let mut results: Vec<Result<WorldStep, GymError>> = Vec::with_capacity(self.len());
        let parts = self
            .worlds
            .chunks_mut(chunk)
            .zip(self.ended.chunks_mut(chunk))
            .zip(actions.chunks(chunk));
        if one_thread {
            for ((worlds, ended), actions) in parts {
                results.extend(step_all(worlds, ended, actions, autoreset, masks));
            }
        } else {
            std::thread::scope(|scope| {
                let handles: Vec<_> = parts
                    .map(|((worlds, ended), actions)| {
                        scope.spawn(move || step_all(worlds, ended, actions, autoreset, masks))
                    })
                    .collect();
                for h in handles {
                    results.extend(h.join().expect("a world's step panicked"));
                }
            });
        }
        results
            .into_iter()
            .enumerate()
            .map(|(i, r)| r.map_err(|e| in_world(i, e)))
            .collect()
    }

    /// Each world's shield mask, as [`GymEnv::action_mask`].
    pub fn action_masks(&self) -> Vec<Vec<bool>> {
        self.worlds.iter().map(GymEnv::action_mask).collect()
    }
}

fn in_world(i: usize, e: GymError) -> GymError {
    GymError::Run(format!("world {i}: {e}"))
}

fn step_all(
    worlds: &mut [GymEnv],
    ended: &mut [bool],
    actions: &[i64],
    autoreset: Autoreset,
    masks: bool,
) -> Vec<Result<WorldStep, GymError>> {
    worlds
        .iter_mut()
        .zip(ended.iter_mut())
        .zip(actions)
        .map(|((world, ended), &action)| {
            let mut s = step_one(world, ended, action, autoreset)?;
            s.action_mask = masks.then(|| world.action_mask());
            Ok(s)
        })
        .collect()
}

fn step_one(
    world: &mut GymEnv,
    ended: &mut bool,
    action: i64,
    autoreset: Autoreset,
) -> Result<WorldStep, GymError> {
    if *ended {
        // Next-step autoreset: this call starts the next episode; its action is not taken.
        let episode_seed = world.next_episode_seed();
        let observation = world.reset(episode_seed)?;
        *ended = false;
        return Ok(WorldStep {
            step: Step {
                observation,
                reward: 0.0,
                terminated: false,
                truncated: false,
                outcome: Outcome::Running,
            },
            final_observation: None,
            episode_seed: Some(episode_seed),
            action_mask: None,
        });
    }
    let mut step = world.step(action)?;
    if !step.outcome.is_done() {
        return Ok(WorldStep {
            step,
            final_observation: None,
            episode_seed: None,
            action_mask: None,
        });
    }
    match autoreset {
        Autoreset::NextStep => {
            *ended = true;
            Ok(WorldStep {
                step,
                final_observation: None,
                episode_seed: None,
                action_mask: None,
            })
        }
        Autoreset::SameStep => {
            let episode_seed = world.next_episode_seed();
            let first = world.reset(episode_seed)?;
            let last = std::mem::replace(&mut step.observation, first);
            Ok(WorldStep {
                step,
                final_observation: Some(last),
                episode_seed: Some(episode_seed),
                action_mask: None,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> Vec<(String, String)> {
        vec![("world".into(), "corridor".into())]
    }

    /// World i of a vector seeded s is the single world seeded s + i, step for step, on
    /// one thread or several.
    #[test]
    fn each_world_is_the_single_world_of_its_seed_whatever_the_threads() {
        for (mode, threads) in [
            (Autoreset::NextStep, 1),
            (Autoreset::NextStep, 3),
            (Autoreset::SameStep, 2),
        ] {
            let n = 20;
            let mut v =
                GymVectorEnv::new(Profile::Tuned, &params(), n, mode, threads, true).unwrap();
            let mut singles: Vec<GymEnv> = (0..n)
                .map(|i| {
                    let mut w = GymEnv::new(Profile::Tuned, &params()).unwrap();
                    w.seed(100 + i as u64);
                    w
                })
                .collect();
            let first = v.reset(Some(100)).unwrap();
            let mut single_ended = vec![false; n];
            for (i, w) in singles.iter_mut().enumerate() {
                let s = w.next_episode_seed();
                assert_eq!(first[i], (w.reset(s).unwrap(), s));
            }
            let mut episodes = 0;
            for t in 0..400_i64 {
                let actions: Vec<i64> = (0..n as i64).map(|i| (i * 7 + t * 3) % 20).collect();
                let got = v.step(&actions).unwrap();
                for (i, w) in singles.iter_mut().enumerate() {
                    let mut want = step_one(w, &mut single_ended[i], actions[i], mode).unwrap();
                    want.action_mask = Some(w.action_mask());
                    assert_eq!(
                        got[i], want,
                        "world {i} step {t} ({mode:?}, {threads} threads)"
                    );
                    episodes += usize::from(want.episode_seed.is_some());
                }
            }
            assert!(episodes > n, "episodes ended and restarted: {episodes}");
        }
    }

    #[test]
    fn same_step_autoreset_hands_back_the_last_observation_and_next_step_skips_the_action() {
        let p = [
            ("world".into(), "corridor".into()),
            ("reward.max_steps".into(), "3".into()),
        ];
        let mut v =
            GymVectorEnv::new(Profile::Tuned, &p, 2, Autoreset::SameStep, 1, false).unwrap();
        v.reset(Some(0)).unwrap();
        let ends: Vec<_> = (0..3).map(|_| v.step(&[2, 2]).unwrap()).collect();
        let last = &ends[2][0];
        assert!(last.step.truncated && last.final_observation.is_some());
        assert!(last.episode_seed.is_some());
        let mut v =
            GymVectorEnv::new(Profile::Tuned, &p, 2, Autoreset::NextStep, 1, false).unwrap();
        v.reset(Some(0)).unwrap();
        for _ in 0..3 {
            v.step(&[2, 2]).unwrap();
        }
        let restart = v.step(&[0, 0]).unwrap();
        assert!(restart[0].episode_seed.is_some() && restart[0].step.reward == 0.0);
        let e = v.step(&[99, 0]).unwrap_err().to_string();
        assert!(e.contains("world 0") && e.contains("action 99"), "{e}");
        let e = v.step(&[0]).unwrap_err().to_string();
        assert!(e.contains("actions: 1 given for 2 worlds"), "{e}");
    }
}
