//! `pernav_gym._core`: [`learner::run::gym::GymEnv`] for Python. Only argument conversion
//! lives here; the observation, reward, termination and route are the learner's.

use learner::{
    config::Profile,
    run::gym::{
        GymEnv,
        vector::{Autoreset, GymVectorEnv},
    },
};
use pyo3::{exceptions::PyValueError, prelude::*, types::PyBytes};

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// One world. Observations come back as little-endian float32 bytes, for
/// `numpy.frombuffer` without a copy per element. Not `unsendable`: Python may use it
/// on a thread of its own, and its garbage collector may free it on any thread.
#[pyclass(name = "Env")]
struct Env {
    inner: GymEnv,
}

#[pymethods]
impl Env {
    /// `profile`: `tuned` or `paper`; `params`: (name, YAML value) pairs, as `-p` takes them.
    #[new]
    fn new(profile: &str, params: Vec<(String, String)>) -> PyResult<Self> {
        Ok(Self {
            inner: GymEnv::new(parse_profile(profile)?, &params).map_err(value_error)?,
        })
    }

    /// Restarts the stream of episode seeds (`reset(seed=...)`).
    fn seed(&mut self, seed: u64) {
        self.inner.seed(seed);
    }

    fn next_episode_seed(&mut self) -> u64 {
        self.inner.next_episode_seed()
    }

    #[getter]
    fn actions(&self) -> usize {
        self.inner.actions()
    }

    #[getter]
    fn observation_size(&self) -> usize {
        self.inner.observation_size()
    }

    #[getter]
    fn observation_bound(&self) -> f32 {
        self.inner.observation_bound()
    }

    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyBytes>> {
        let obs = self.inner.reset(seed).map_err(value_error)?;
        Ok(bytes(py, &obs))
    }

    /// `(observation, reward, terminated, truncated, outcome)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: i64,
    ) -> PyResult<(Bound<'py, PyBytes>, f64, bool, bool, &'static str)> {
        let s = self.inner.step(action).map_err(value_error)?;
        Ok((
            bytes(py, &s.observation),
            s.reward,
            s.terminated,
            s.truncated,
            s.outcome.as_str(),
        ))
    }

    /// `(rgb bytes, width, height)`.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyBytes>, u32, u32)> {
        let (rgb, w, h) = self.inner.render().map_err(value_error)?;
        Ok((PyBytes::new(py, &rgb), w, h))
    }

    fn action_mask(&self) -> Vec<bool> {
        self.inner.action_mask()
    }

    /// The configuration in force, as `learner train --print-config` prints it.
    fn config_yaml(&self) -> PyResult<String> {
        serde_yaml_ng::to_string(self.inner.config()).map_err(value_error)
    }
}

fn parse_profile(profile: &str) -> PyResult<Profile> {
    match profile {
        "tuned" => Ok(Profile::Tuned),
        "paper" => Ok(Profile::Paper),
        other => Err(value_error(format!(
            "profile {other:?}: expected \"tuned\" or \"paper\""
        ))),
    }
}

/// N worlds in one call. Arrays come back as little-endian bytes for `numpy.frombuffer`:
/// observations float32 (N × size), rewards float64, flags one byte each.
#[pyclass(name = "VectorEnv")]
struct VectorEnv {
    inner: GymVectorEnv,
}

/// `(observations, episode seeds)` of a reset.
type Reset<'py> = (Bound<'py, PyBytes>, Vec<u64>);

/// `(observations, rewards, terminated, truncated, outcomes, final observations (N × size,
/// zero where none), has final, episode seeds (0 where none), has episode seed, masks
/// (N × actions, empty when not asked for))`.
type VectorStep<'py> = (
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    Vec<&'static str>,
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    Vec<u64>,
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
);

#[pymethods]
impl VectorEnv {
    /// `autoreset`: `next_step` or `same_step`; `threads` 0: one per core; `masks`: each
    /// step also gives the shield's masks.
    #[new]
    fn new(
        profile: &str,
        params: Vec<(String, String)>,
        num_envs: usize,
        autoreset: &str,
        threads: usize,
        masks: bool,
    ) -> PyResult<Self> {
        let autoreset = match autoreset {
            "next_step" => Autoreset::NextStep,
            "same_step" => Autoreset::SameStep,
            other => {
                return Err(value_error(format!(
                    "autoreset_mode {other:?}: expected \"next_step\" or \"same_step\""
                )));
            }
        };
        let inner = GymVectorEnv::new(
            parse_profile(profile)?,
            &params,
            num_envs,
            autoreset,
            threads,
            masks,
        )
        .map_err(value_error)?;
        Ok(Self { inner })
    }

    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Reset<'py>> {
        let started = py.detach(|| self.inner.reset(seed)).map_err(value_error)?;
        let obs: Vec<f32> = started
            .iter()
            .flat_map(|(o, _)| o.iter().copied())
            .collect();
        Ok((
            bytes(py, &obs),
            started.into_iter().map(|(_, s)| s).collect(),
        ))
    }

    fn step<'py>(&mut self, py: Python<'py>, actions: Vec<i64>) -> PyResult<VectorStep<'py>> {
        let steps = py
            .detach(|| self.inner.step(&actions))
            .map_err(value_error)?;
        let size = self.inner.world(0).observation_size();
        let mut obs = Vec::with_capacity(steps.len() * size);
        let mut finals = vec![0.0_f32; steps.len() * size];
        let mut rewards = Vec::with_capacity(steps.len() * 8);
        for (i, s) in steps.iter().enumerate() {
            obs.extend_from_slice(&s.step.observation);
            rewards.extend_from_slice(&s.step.reward.to_le_bytes());
            if let Some(f) = &s.final_observation {
                finals[i * size..(i + 1) * size].copy_from_slice(f);
            }
        }
        let flags = |f: &dyn Fn(&learner::run::gym::vector::WorldStep) -> bool| {
            PyBytes::new(
                py,
                &steps.iter().map(|s| u8::from(f(s))).collect::<Vec<u8>>(),
            )
        };
        Ok((
            bytes(py, &obs),
            PyBytes::new(py, &rewards),
            flags(&|s| s.step.terminated),
            flags(&|s| s.step.truncated),
            steps.iter().map(|s| s.step.outcome.as_str()).collect(),
            bytes(py, &finals),
            flags(&|s| s.final_observation.is_some()),
            steps.iter().map(|s| s.episode_seed.unwrap_or(0)).collect(),
            flags(&|s| s.episode_seed.is_some()),
            PyBytes::new(
                py,
                &steps
                    .iter()
                    .filter_map(|s| s.action_mask.as_deref())
                    .flatten()
                    .map(|&m| u8::from(m))
                    .collect::<Vec<u8>>(),
            ),
        ))
    }

    /// Every world's shield mask, N × actions bytes.
    fn action_masks<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let m: Vec<u8> = self
            .inner
            .action_masks()
            .into_iter()
            .flatten()
            .map(u8::from)
            .collect();
        PyBytes::new(py, &m)
    }

    /// World i now, as `Env.render`.
    fn render<'py>(&self, py: Python<'py>, i: usize) -> PyResult<(Bound<'py, PyBytes>, u32, u32)> {
        if i >= self.inner.len() {
            return Err(value_error(format!(
                "world {i}: there are {}",
                self.inner.len()
            )));
        }
        let (rgb, w, h) = self.inner.world(i).render().map_err(value_error)?;
        Ok((PyBytes::new(py, &rgb), w, h))
    }
}

fn bytes<'py>(py: Python<'py>, values: &[f32]) -> Bound<'py, PyBytes> {
    let raw: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    PyBytes::new(py, &raw)
}

/// The episode seed of trial `index` of `learner eval --seed seed`.
#[pyfunction]
fn trial_seed(seed: u64, index: u32) -> u64 {
    learner::eval::trial_seed(seed, index)
}

/// The `trial_seed` seed of the pairs `learner train --seed seed` validates on.
#[pyfunction]
fn validation_seed(seed: u64) -> u64 {
    learner::train::validation_seed(seed)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<VectorEnv>()?;
    m.add_function(wrap_pyfunction!(trial_seed, m)?)?;
    m.add_function(wrap_pyfunction!(validation_seed, m)?)?;
    Ok(())
}
