//! `parallel_updates`: the gradient steps on a thread of their own beside acting, the
//! actor–learner split of Ape-X inside one process.
//!
//! Each turn of the loop is a barrier. There, the transitions of the last step join the
//! replay buffer, the gradient steps they earned are counted off `update_credit`, and the
//! acting network takes the learner's weights. Then two threads run until the next
//! barrier: the learner takes those steps while the environments take the next one. So
//! step k acts on the weights from before step k − 1's updates, one step staler than the
//! sequential loop; what each thread reads is fixed at the barrier, so a fixed seed gives
//! the same run however the threads are scheduled. The replay batches come from a stream
//! of their own, reseeded from the seed and the update count, so a resumed run samples as
//! the uninterrupted one did.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{Learning, TrainError, Trainer, learn_batches, store, take_owed};
use crate::{
    agent::Agent,
    replay::{ReplayBuffer, Uniform},
    rollout::EpisodeSpec,
    run::lockstep::{Ended, Lockstep},
    transport::{Transport, episode_seed},
};

/// Replay batches' stream, apart from the episodes' and acting's.
const SAMPLING_STREAM: u64 = 0x5a3b_1e00_0000_0000;

/// The learning half of a trainer while the loop runs: the agent it trains and the replay
/// buffer, moved out of the trainer (which acts on a copy and collects transitions).
pub(super) struct Beside {
    training: Agent,
    replay: Box<dyn ReplayBuffer>,
    /// libtorch threads each half takes: `threads` shared between the two.
    threads: i32,
}

impl Beside {
    /// Splits `trainer`: it keeps a copy of the network to act with.
    ///
    /// # Errors
    /// libtorch cannot build the copy, or the configuration's mirror does not fit it.
    pub(super) fn new(trainer: &mut Trainer) -> Result<Self, TrainError> {
        let c = &trainer.config;
        let mut acting = Agent::new(
            c.agent.clone(),
            c.observation.dim(),
            c.actions.len(),
            trainer.agent.device,
            c.seed,
        )?;
        acting.online_vars.copy(&trainer.agent.online_vars)?;
        c.set_acting(&mut acting).map_err(TrainError::Config)?;
        let placeholder = Box::new(Uniform::new(1, c.observation.dim()));
        let threads = (c.threads / 2).max(1);
        tch::set_num_threads(threads);
        trainer.pending = Some(vec![]);
        Ok(Self {
            training: std::mem::replace(&mut trainer.agent, acting),
            replay: std::mem::replace(&mut trainer.replay, placeholder),
            threads,
        })
    }

    /// One turn: at the barrier, the last step's transitions into the buffer and the
    /// acting network brought up to date; then the learner takes the steps they earned
    /// while every environment takes one step.
    ///
    /// # Errors
    /// A gradient step or an environment failed.
    pub(super) fn step<T: Transport>(
        &mut self,
        trainer: &mut Trainer,
        lockstep: &mut Lockstep<f64>,
        envs: &mut [T],
        spec: &EpisodeSpec,
        next_episode: &mut u32,
    ) -> Result<Vec<Ended<f64>>, TrainError> {
        let job = self.barrier(trainer)?;
        let (training, replay) = (&mut self.training, &mut *self.replay);
        let threads = self.threads;
        let (ended, shown) = std::thread::scope(|s| {
            let learner = s.spawn(move || {
                // OpenMP's thread count is the calling thread's: a new thread starts at
                // the machine's, and MKL would fork that many for every product.
                tch::set_num_threads(threads);
                job.run(training, replay)
            });
            let mut learning = Learning {
                trainer: &mut *trainer,
                next_episode,
            };
            let ended = lockstep.step(&mut learning, envs, spec);
            let shown = learner
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            (ended, shown)
        });
        trainer.show(shown?);
        ended
    }

    /// Runs `f` on the whole trainer (validation, checkpoints): the steps owed taken first,
    /// so that what it sees and saves is one consistent state. Without `beside`, `f` alone.
    ///
    /// # Errors
    /// A gradient step failed, or `f` did.
    pub(super) fn within<R>(
        beside: &mut Option<Self>,
        trainer: &mut Trainer,
        f: impl FnOnce(&mut Trainer) -> Result<R, TrainError>,
    ) -> Result<R, TrainError> {
        let Some(this) = beside else {
            return f(trainer);
        };
        this.settle(trainer)?;
        this.swap(trainer);
        let result = f(trainer);
        this.swap(trainer);
        result
    }

    /// Gives the trainer its learning half back, every step owed taken.
    ///
    /// # Errors
    /// A gradient step failed.
    pub(super) fn finish(mut self, trainer: &mut Trainer) -> Result<(), TrainError> {
        self.settle(trainer)?;
        self.swap(trainer);
        trainer.pending = None;
        tch::set_num_threads(trainer.config.threads);
        Ok(())
    }

    /// The last step's transitions into the buffer, the whole steps they earned counted
    /// off, the acting network given the learner's weights: what both threads start from,
    /// and the learner's next steps.
    fn barrier(&mut self, trainer: &mut Trainer) -> Result<Job, TrainError> {
        for t in trainer
            .pending
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
        {
            store(&mut *self.replay, trainer.mirror.as_ref(), t, None);
        }
        let owed = if self.replay.len() >= trainer.config.batch_size {
            take_owed(&mut trainer.update_credit, u64::MAX)
        } else {
            0
        };
        self.lend_weights(trainer)?;
        // The batches come from a stream reseeded from the seed and the update count, so a
        // resumed run samples as the uninterrupted one did.
        let seed = episode_seed(trainer.config.seed ^ SAMPLING_STREAM, self.training.updates);
        Ok(Job {
            owed,
            progress: trainer.progress(),
            batch_size: trainer.config.batch_size,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    /// The acting copy takes the learner's weights (and its count of updates, which the
    /// metrics rows show).
    fn lend_weights(&self, trainer: &mut Trainer) -> Result<(), TrainError> {
        trainer.agent.online_vars.copy(&self.training.online_vars)?;
        trainer.agent.updates = self.training.updates;
        Ok(())
    }

    /// The barrier, and the steps owed taken here and now.
    pub(super) fn settle(&mut self, trainer: &mut Trainer) -> Result<(), TrainError> {
        let shown = self
            .barrier(trainer)?
            .run(&mut self.training, &mut *self.replay)?;
        trainer.show(shown);
        self.lend_weights(trainer)
    }

    /// Trades halves with the trainer: the learning agent and buffer in, the acting copy
    /// and the placeholder out (or back).
    fn swap(&mut self, trainer: &mut Trainer) {
        std::mem::swap(&mut self.training, &mut trainer.agent);
        std::mem::swap(&mut self.replay, &mut trainer.replay);
    }
}

/// The learner's steps between two barriers, all fixed at the first.
struct Job {
    owed: u64,
    /// Training progress (β, the learning rate).
    progress: f64,
    batch_size: usize,
    rng: ChaCha8Rng,
}

impl Job {
    /// Each step's loss and mean Q.
    fn run(
        mut self,
        training: &mut Agent,
        replay: &mut dyn ReplayBuffer,
    ) -> Result<Vec<(f64, f64)>, TrainError> {
        learn_batches(
            training,
            replay,
            &mut self.rng,
            self.batch_size,
            self.progress,
            self.owed,
        )
    }
}
