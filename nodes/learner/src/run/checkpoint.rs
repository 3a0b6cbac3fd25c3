//! Checkpoints: `online.safetensors` and `target.safetensors` (loadable by Python torch via
//! `safetensors.torch.load_file`), `optimizer.safetensors` (Adam's moments or RMSprop's
//! averages, and step counts), and `state.json` with everything else a resume needs
//! (config, counters, RNG, optionally the replay buffer). A checkpoint directory is
//! replaced as a whole: written beside, then renamed into place, so a crash mid-save never
//! loses the previous one.

use std::path::{Path, PathBuf};

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

#[cfg(feature = "torch")]
use crate::agent::Agent;
use crate::{config::TrainConfig, replay::Storage};

/// Format version of `state.json`.
const VERSION: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("checkpoint {path}: {reason}")]
    Io { path: PathBuf, reason: String },
    #[error("checkpoint {path}: `{field}`: {reason}")]
    Invalid {
        path: PathBuf,
        field: String,
        reason: String,
    },
    #[cfg(feature = "torch")]
    #[error("checkpoint {path}: libtorch: {source}")]
    Torch {
        path: PathBuf,
        source: tch::TchError,
    },
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ReplayState {
    pub storage: Storage,
    /// PER only: p^α per stored slot and the running max priority.
    pub priorities: Option<(Vec<f64>, f64)>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    pub version: u32,
    pub config: TrainConfig,
    pub episode: u32,
    pub env_steps: u64,
    pub updates: u64,
    pub rng: ChaCha8Rng,
    pub best_success: f64,
    /// Wall-clock seconds of training so far (earlier checkpoints lack it: 0).
    #[serde(default)]
    pub wall_time: f64,
    /// Gradient steps owed (the replay ratio's fraction carried over).
    #[serde(default)]
    pub update_credit: f64,
    pub replay: Option<ReplayState>,
    #[cfg(feature = "torch")]
    #[serde(skip)]
    online: Option<Vec<(String, tch::Tensor)>>,
    #[cfg(feature = "torch")]
    #[serde(skip)]
    target: Option<Vec<(String, tch::Tensor)>>,
    /// Empty for plain SGD, which has no state.
    #[cfg(feature = "torch")]
    #[serde(skip)]
    optimizer: Vec<(String, tch::Tensor)>,
}

/// The optimizer's state beside the weights.
#[cfg(feature = "torch")]
const OPTIMIZER_FILE: &str = "optimizer.safetensors";

#[cfg(feature = "torch")]
fn named(vs: &tch::nn::VarStore) -> Vec<(String, tch::Tensor)> {
    let mut v: Vec<_> = vs
        .variables()
        .into_iter()
        .map(|(k, t)| (k, t.detach().to_device(tch::Device::Cpu).copy()))
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

/// The counters and generator of a training run, as a checkpoint keeps them.
#[derive(Clone, Debug)]
pub struct Progress {
    pub episode: u32,
    pub env_steps: u64,
    pub rng: ChaCha8Rng,
    pub best_success: f64,
    pub wall_time: f64,
    pub update_credit: f64,
}

#[cfg(feature = "torch")]
impl Checkpoint {
    /// Snapshots a run: its configuration, progress, agent and (optionally) replay.
    ///
    /// # Errors
    /// libtorch refuses to hand over the optimizer's state (never seen).
    pub fn capture(
        config: &TrainConfig,
        progress: Progress,
        agent: &Agent,
        replay: Option<ReplayState>,
    ) -> Result<Self, CheckpointError> {
        Ok(Self {
            version: VERSION,
            config: config.clone(),
            episode: progress.episode,
            env_steps: progress.env_steps,
            updates: agent.updates,
            rng: progress.rng,
            best_success: progress.best_success,
            wall_time: progress.wall_time,
            update_credit: progress.update_credit,
            replay,
            online: Some(named(&agent.online_vars)),
            target: Some(named(&agent.target_vars)),
            optimizer: agent
                .optimizer_state()
                .map_err(|e| io(Path::new("optimizer"), e))?,
        })
    }
}

pub(crate) fn io(path: &Path, e: impl std::fmt::Display) -> CheckpointError {
    CheckpointError::Io {
        path: path.into(),
        reason: e.to_string(),
    }
}

/// Writes `bytes` to `path` through a temp file and a rename.
///
/// # Errors
/// The directory is not writable.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

#[cfg(feature = "torch")]
/// Saves `ckpt` as the directory `dir`, replacing any previous one only once complete.
///
/// # Errors
/// I/O or libtorch failures; the previous checkpoint is then still in place.
pub fn save(dir: &Path, ckpt: &Checkpoint) -> Result<(), CheckpointError> {
    let tmp = dir.with_extension("partial");
    let old = dir.with_extension("old");
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).map_err(|e| io(&tmp, e))?;
    for (file, tensors) in [
        ("online.safetensors", &ckpt.online),
        ("target.safetensors", &ckpt.target),
    ] {
        let tensors = tensors
            .as_ref()
            .ok_or_else(|| io(dir, "no weights captured"))?;
        let path = tmp.join(file);
        tch::Tensor::write_safetensors(tensors, &path)
            .map_err(|source| CheckpointError::Torch { path, source })?;
    }
    if !ckpt.optimizer.is_empty() {
        let path = tmp.join(OPTIMIZER_FILE);
        tch::Tensor::write_safetensors(&ckpt.optimizer, &path)
            .map_err(|source| CheckpointError::Torch { path, source })?;
    }
    let state = serde_json::to_vec(ckpt).map_err(|e| io(dir, e))?;
    std::fs::write(tmp.join("state.json"), state).map_err(|e| io(&tmp, e))?;
    let _ = std::fs::remove_dir_all(&old);
    if dir.exists() {
        std::fs::rename(dir, &old).map_err(|e| io(dir, e))?;
    }
    std::fs::rename(&tmp, dir).map_err(|e| io(dir, e))?;
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

/// The directory to read: `dir`, or the previous one if a save was cut off mid-rename.
fn existing(dir: &Path) -> PathBuf {
    if dir.join("state.json").exists() {
        dir.into()
    } else {
        dir.with_extension("old")
    }
}

/// Reads `state.json` of a checkpoint directory.
///
/// # Errors
/// Missing or malformed files, naming the field.
pub fn load_state(dir: &Path) -> Result<Checkpoint, CheckpointError> {
    let dir = existing(dir);
    let path = dir.join("state.json");
    let text = std::fs::read(&path).map_err(|e| io(&path, e))?;
    parse_state(&text, path)
}

/// [`load_state`] on bytes already read; `path` names them in errors.
///
/// # Errors
/// As [`load_state`], but for reading.
pub fn parse_state(text: &[u8], path: PathBuf) -> Result<Checkpoint, CheckpointError> {
    let mut de = serde_json::Deserializer::from_slice(text);
    let ckpt: Checkpoint =
        serde_path_to_error::deserialize(&mut de).map_err(|e| CheckpointError::Invalid {
            path: path.clone(),
            field: e.path().to_string(),
            reason: e.into_inner().to_string(),
        })?;
    if ckpt.version != VERSION {
        return Err(CheckpointError::Invalid {
            path,
            field: "version".into(),
            reason: format!("{} is not {VERSION}", ckpt.version),
        });
    }
    ckpt.config
        .validate()
        .map_err(|reason| CheckpointError::Invalid {
            path: path.clone(),
            field: "config".into(),
            reason,
        })?;
    Ok(ckpt)
}

#[cfg(feature = "torch")]
/// Loads weights into an agent whose network shape matches the checkpoint's config.
///
/// # Errors
/// Missing files or tensors of the wrong shape.
pub fn load_weights(dir: &Path, agent: &mut Agent) -> Result<(), CheckpointError> {
    let dir = existing(dir);
    for (file, vs) in [
        ("online.safetensors", &mut agent.online_vars),
        ("target.safetensors", &mut agent.target_vars),
    ] {
        let path = dir.join(file);
        vs.load(&path)
            .map_err(|source| CheckpointError::Torch { path, source })?;
    }
    Ok(())
}

#[cfg(feature = "torch")]
/// Restores the optimizer's state if the checkpoint has it. Checkpoints written before it
/// was saved resume with a fresh optimizer state (and say so).
///
/// # Errors
/// An unreadable file, or tensors that do not fit the optimizer, by name.
pub fn load_optimizer(dir: &Path, agent: &mut Agent) -> Result<(), CheckpointError> {
    let dir = existing(dir);
    let path = dir.join(OPTIMIZER_FILE);
    if !path.exists() {
        if agent.optimizer_has_state() {
            tracing::warn!(
                checkpoint = %dir.display(),
                "no {OPTIMIZER_FILE}: resuming with a fresh optimizer state"
            );
        }
        return Ok(());
    }
    let named = tch::Tensor::read_safetensors(&path).map_err(|source| CheckpointError::Torch {
        path: path.clone(),
        source,
    })?;
    agent
        .load_optimizer_state(&named)
        .map_err(|e| CheckpointError::Invalid {
            path,
            field: match &e {
                crate::optim::OptimError::State { name, .. } => name.clone(),
                crate::optim::OptimError::Torch(_) => "optimizer".into(),
            },
            reason: e.to_string(),
        })
}

#[cfg(feature = "torch")]
/// The policy stored in a checkpoint, ready to act, with the configuration it was trained
/// under (eval, drive and inspection all start here).
///
/// # Errors
/// As [`load_state`] and [`load_weights`], or libtorch refusing the network.
pub fn load_agent(
    dir: &Path,
    device: tch::Device,
) -> Result<(Agent, TrainConfig), CheckpointError> {
    let config = load_state(dir)?.config;
    let mut agent = Agent::new(
        config.agent.clone(),
        config.observation.dim(),
        config.actions.len(),
        device,
        0,
    )
    .map_err(|source| CheckpointError::Torch {
        path: dir.into(),
        source,
    })?;
    load_weights(dir, &mut agent)?;
    config
        .set_acting(&mut agent)
        .map_err(|reason| CheckpointError::Invalid {
            path: dir.join("state.json"),
            field: "config.agent.mirror".into(),
            reason,
        })?;
    Ok((agent, config))
}

/// [`load_agent`] without libtorch: the feed-forward policy in plain Rust
/// ([`crate::rl::Mlp`]), the same function of the same weights.
///
/// # Errors
/// As [`load_state`]; a recurrent network, or weights that do not fit the configuration,
/// by tensor name.
pub fn load_mlp(dir: &Path) -> Result<(crate::rl::Mlp, TrainConfig), CheckpointError> {
    let config = load_state(dir)?.config;
    let dir = existing(dir);
    let invalid = |field: &str, reason: String| CheckpointError::Invalid {
        path: dir.clone(),
        field: field.into(),
        reason,
    };
    let mut policy = crate::rl::Mlp::load(
        &dir,
        &config.agent,
        config.observation.dim(),
        config.actions.len(),
    )
    .map_err(|e| match e {
        crate::rl::policy::PolicyError::Recurrent => {
            invalid("config.agent.recurrent", e.to_string())
        }
        e => invalid("online.safetensors", e.to_string()),
    })?;
    let symmetry = config
        .symmetry()
        .map_err(|e| invalid("config.agent.mirror", e))?;
    policy
        .set_symmetry(symmetry)
        .map_err(|e| invalid("config.agent.mirror", e.to_string()))?;
    Ok((policy, config))
}
