//! The loop that drives many robots in lockstep, written once: fill every free slot with
//! an episode, choose every action in one batched forward pass, send every command, then
//! take every answer. Training, evaluation and the Ape-X actor differ only in what they
//! do with a step (learn from it, record it, publish it) and how they start or restart an
//! episode; each says so through [`Steps`].
//!
//! Sending all commands before receiving any answer overlaps the round trips: N robots
//! over DDS step in one round trip's time, not N.

use crate::{
    env::shield::Surroundings,
    optim::OptimError,
    replay::{Sequence, Transition},
    rollout::{EpisodeResult, EpisodeSpec, RolloutError, Running},
    transport::Transport,
};

/// What one caller of the loop does at each of its turns.
pub trait Steps<T: Transport> {
    /// What the caller keeps with each episode in flight (training: the ε it began with).
    type Tag;
    type Error: From<RolloutError>;

    /// An episode for a free slot, or `None` to leave the slot empty (no trials left).
    ///
    /// # Errors
    /// The episode cannot be started.
    fn start(
        &mut self,
        env: &mut T,
        spec: &EpisodeSpec,
    ) -> Result<Option<(Running, Self::Tag)>, Self::Error>;

    /// The action of every episode in flight, in slot order: `features` holds their
    /// network inputs one after another, `memory` a recurrent policy's states before them
    /// (to be left holding the states after; empty for a feed-forward one), `around` what
    /// the shield judges each one's actions against.
    fn act(&mut self, features: &[f32], memory: &mut [f32], around: &[Surroundings]) -> Vec<i64>;

    /// An action to send in place of the policy's in `running`'s episode (a teacher's),
    /// or `None` to send the policy's. The transitions it leads to come marked as
    /// demonstrations.
    fn guide(&mut self, running: &Running) -> Option<i64> {
        let _ = running;
        None
    }

    /// A finished transition: learn from it, send it on, or let it go.
    ///
    /// # Errors
    /// The caller's learning step failed.
    fn transition(&mut self, transition: Transition) -> Result<(), OptimError>;

    /// A finished sequence (a recurrent learner's episodes are cut into them).
    fn sequence(&mut self, sequence: Sequence) {
        let _ = sequence;
    }

    /// One environment's step is done (its transitions handed over).
    fn stepped(&mut self) {}

    /// A step failed: the episode to run in its place, `None` to free the slot, or an
    /// error to stop the loop.
    ///
    /// # Errors
    /// The failure is one the caller does not recover from.
    fn failed(
        &mut self,
        env: &mut T,
        spec: &EpisodeSpec,
        running: Running,
        tag: Self::Tag,
        error: RolloutError,
    ) -> Result<Option<(Running, Self::Tag)>, Self::Error>;
}

/// An episode that ended in the last step.
pub struct Ended<Tag> {
    pub index: u32,
    pub seed: u64,
    pub tag: Tag,
    pub result: EpisodeResult,
}

/// One slot per environment, each with its episode in flight.
pub struct Lockstep<Tag> {
    slots: Vec<Option<(Running, Tag)>>,
    features: Vec<f32>,
    memory: Vec<f32>,
}

impl<Tag> Lockstep<Tag> {
    /// Empty slots for `envs` environments.
    pub fn new(envs: usize) -> Self {
        Self {
            slots: (0..envs).map(|_| None).collect(),
            features: Vec::new(),
            memory: Vec::new(),
        }
    }

    /// No episode in flight (after [`Lockstep::step`]: nothing was left to start).
    pub fn is_idle(&self) -> bool {
        self.slots.iter().all(Option::is_none)
    }

    /// Fills the free slots (in slot order), then steps every episode in flight once;
    /// returns those that ended, in slot order.
    ///
    /// # Errors
    /// Starting an episode failed, or [`Steps::failed`] gave up on a failed step.
    pub fn step<T: Transport, S: Steps<T, Tag = Tag>>(
        &mut self,
        steps: &mut S,
        envs: &mut [T],
        spec: &EpisodeSpec,
    ) -> Result<Vec<Ended<Tag>>, S::Error> {
        for (slot, env) in self.slots.iter_mut().zip(envs.iter_mut()) {
            if slot.is_none() {
                *slot = steps.start(env, spec)?;
            }
        }
        if self.is_idle() {
            return Ok(vec![]);
        }
        self.features.clear();
        self.memory.clear();
        for (running, _) in self.slots.iter().flatten() {
            self.features.extend_from_slice(running.features());
            self.memory.extend_from_slice(running.memory());
        }
        let around: Vec<Surroundings> = self
            .slots
            .iter()
            .flatten()
            .map(|(r, _)| r.surroundings())
            .collect();
        let chosen = steps.act(&self.features, &mut self.memory, &around);
        // A guided slot's action is its teacher's, and so are its transitions (a teacher
        // drives its whole episode, so every n-step window in it starts on its action).
        let (actions, guided): (Vec<i64>, Vec<bool>) = self
            .slots
            .iter()
            .flatten()
            .zip(chosen)
            .map(|((running, _), a)| match steps.guide(running) {
                Some(teacher) => (teacher, true),
                None => (a, false),
            })
            .unzip();
        let mut actions = actions.into_iter();
        let mut guided = guided.into_iter();
        let width = spec.memory;
        if width > 0 {
            for ((running, _), next) in self
                .slots
                .iter_mut()
                .flatten()
                .zip(self.memory.chunks(width))
            {
                running.set_memory(next);
            }
        }
        let sent: Vec<Result<(), RolloutError>> = self
            .slots
            .iter_mut()
            .zip(envs.iter_mut())
            .map(|(slot, env)| match slot.as_mut() {
                Some((running, _)) => running.send(env, spec, actions.next().unwrap_or_default()),
                None => Ok(()),
            })
            .collect();
        let mut ended = vec![];
        for ((slot, env), sent) in self.slots.iter_mut().zip(envs.iter_mut()).zip(sent) {
            let Some((running, _)) = slot.as_mut() else {
                continue;
            };
            let demonstration = guided.next().unwrap_or_default();
            let mut emit = |t: Transition| steps.transition(Transition { demonstration, ..t });
            let finished = sent.and_then(|()| running.finish(env, spec, &mut emit));
            for sequence in running.take_sequences() {
                steps.sequence(sequence);
            }
            match finished {
                Ok(done) => {
                    steps.stepped();
                    if let Some(result) = done {
                        if let Some(outcome) = result.outcome {
                            env.ended(outcome.as_str());
                        }
                        let (running, tag) = slot.take().expect("slot in flight");
                        ended.push(Ended {
                            index: running.index,
                            seed: running.seed,
                            tag,
                            result,
                        });
                    }
                }
                Err(e) => {
                    let (running, tag) = slot.take().expect("slot in flight");
                    *slot = steps.failed(env, spec, running, tag, e)?;
                }
            }
        }
        Ok(ended)
    }

    /// Hands every episode in flight to `again`, which returns the one to run in its
    /// place (training restarts them after validation has used the simulators).
    ///
    /// # Errors
    /// As `again`.
    pub fn restart<T, E>(
        &mut self,
        envs: &mut [T],
        mut again: impl FnMut(&mut T, Running, Tag) -> Result<(Running, Tag), E>,
    ) -> Result<(), E> {
        for (slot, env) in self.slots.iter_mut().zip(envs.iter_mut()) {
            if let Some((running, tag)) = slot.take() {
                *slot = Some(again(env, running, tag)?);
            }
        }
        Ok(())
    }
}
