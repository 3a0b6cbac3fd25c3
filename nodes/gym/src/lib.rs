//! `pernav_gym._core`: [`learner::run::gym::GymEnv`] for Python. Only argument conversion
//! lives here; the observation, reward, termination and route are the learner's.

use learner::{config::Profile, run::gym::GymEnv};
use pyo3::{exceptions::PyValueError, prelude::*, types::PyBytes};

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// One world. Observations come back as little-endian float32 bytes, for
/// `numpy.frombuffer` without a copy per element.
#[pyclass(name = "Env", unsendable)]
struct Env {
    inner: GymEnv,
}

#[pymethods]
impl Env {
    /// `profile`: `tuned` or `paper`; `params`: (name, YAML value) pairs, as `-p` takes them.
    #[new]
    fn new(profile: &str, params: Vec<(String, String)>) -> PyResult<Self> {
        let profile = match profile {
            "tuned" => Profile::Tuned,
            "paper" => Profile::Paper,
            other => {
                return Err(value_error(format!(
                    "profile {other:?}: expected \"tuned\" or \"paper\""
                )));
            }
        };
        Ok(Self {
            inner: GymEnv::new(profile, &params).map_err(value_error)?,
        })
    }

    #[getter]
    fn actions(&self) -> usize {
        self.inner.actions()
    }

    #[getter]
    fn observation_size(&self) -> usize {
        self.inner.observation_size()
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

fn bytes<'py>(py: Python<'py>, values: &[f32]) -> Bound<'py, PyBytes> {
    let raw: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    PyBytes::new(py, &raw)
}

/// The episode seed of trial `index` of `learner eval --seed seed`.
#[pyfunction]
fn trial_seed(seed: u64, index: u32) -> u64 {
    learner::eval::trial_seed(seed, index)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_function(wrap_pyfunction!(trial_seed, m)?)?;
    Ok(())
}
