//! Acting without learning: what a greedy policy needs from a Q-network, and the
//! feed-forward network evaluated in plain Rust from a checkpoint's `online.safetensors`,
//! so that a robot's computer can drive without libtorch.

use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector};

use super::{agent_config::AgentConfig, symmetry::Symmetry};

/// A greedy policy: Q(s, ·) for a batch, and the best action of each row.
pub trait Policy {
    /// Width of the state a recurrent network carries through an episode (0: none).
    fn memory_width(&self) -> usize;

    /// Q(s, ·) for `observations` (`[n · obs_dim]`): `[n][A]`. A recurrent network reads
    /// each row's h_{t−1} from `memory` and leaves h_t there; a feed-forward one ignores it.
    fn q_values_batch(&self, observations: &[f32], memory: &mut [f32]) -> Vec<Vec<f32>>;

    /// The greedy action of each row (one forward pass).
    fn greedy_batch(&self, observations: &[f32], memory: &mut [f32]) -> Vec<i64> {
        self.q_values_batch(observations, memory)
            .iter()
            .map(|q| argmax(q))
            .collect()
    }

    /// The greedy action of each row among those `allowed` marks (all when `None`).
    fn greedy_batch_within(
        &self,
        observations: &[f32],
        memory: &mut [f32],
        allowed: Option<&[Vec<bool>]>,
    ) -> Vec<i64> {
        let Some(masks) = allowed else {
            return self.greedy_batch(observations, memory);
        };
        self.q_values_batch(observations, memory)
            .iter()
            .zip(masks)
            .map(|(q, mask)| argmax_within(q, mask))
            .collect()
    }
}

/// Index of the largest value (the last of equals; 0 for an empty slice).
pub fn argmax(q: &[f32]) -> i64 {
    q.iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i as i64)
}

/// Index of the largest value among those `allowed` marks (all of them if it marks none).
pub fn argmax_within(q: &[f32], allowed: &[bool]) -> i64 {
    q.iter()
        .zip(allowed)
        .enumerate()
        .filter(|(_, (_, ok))| **ok)
        .max_by(|a, b| a.1.0.total_cmp(b.1.0))
        .map_or_else(|| argmax(q), |(i, _)| i as i64)
}

#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error("{path}: {reason}")]
    Read { path: PathBuf, reason: String },
    #[error("{path}: tensor `{name}`: {reason}")]
    Tensor {
        path: PathBuf,
        name: String,
        reason: String,
    },
    #[error(
        "a recurrent checkpoint (agent.recurrent) needs the libtorch build: `learner drive`, not this one"
    )]
    Recurrent,
    #[error("the mirror: {0}")]
    Mirror(String),
}

/// One fully connected layer, y = W x + b, in f64: libtorch's f32 sums round in an order
/// of their own, and f64 keeps ours within a rounding of the exact value, so the two part
/// only where Q-values tie to the last bit.
#[derive(Clone, Debug)]
struct Linear {
    weight: DMatrix<f64>,
    bias: DVector<f64>,
}

impl Linear {
    /// `[out, in]` and `[out]` from the file, as libtorch's `nn::linear` stores them.
    fn read(
        tensors: &safetensors::SafeTensors,
        path: &Path,
        layer: &str,
        from: usize,
        to: usize,
    ) -> Result<Self, PolicyError> {
        let weight = read_f32(tensors, path, &format!("{layer}.weight"), &[to, from])?;
        let bias = read_f32(tensors, path, &format!("{layer}.bias"), &[to])?;
        Ok(Self {
            // Row-major [out, in] is column-major [in, out]: transposed on reading.
            weight: DMatrix::from_row_slice(to, from, &weight).map(f64::from),
            bias: DVector::from_vec(bias).map(f64::from),
        })
    }

    /// W X + b for the columns of `x` (`[in, n]` → `[out, n]`).
    fn forward(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let mut y = &self.weight * x;
        for mut column in y.column_iter_mut() {
            column += &self.bias;
        }
        y
    }
}

fn read_f32(
    tensors: &safetensors::SafeTensors,
    path: &Path,
    name: &str,
    shape: &[usize],
) -> Result<Vec<f32>, PolicyError> {
    let bad = |reason: String| PolicyError::Tensor {
        path: path.into(),
        name: name.into(),
        reason,
    };
    let view = tensors
        .tensor(name)
        .map_err(|_| bad("missing (is this a feed-forward checkpoint of this shape?)".into()))?;
    if view.dtype() != safetensors::Dtype::F32 {
        return Err(bad(format!("{:?}, expected F32", view.dtype())));
    }
    if view.shape() != shape {
        return Err(bad(format!("shape {:?}, expected {shape:?}", view.shape())));
    }
    let values: Vec<f32> = view
        .data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    if values.iter().any(|v| !v.is_finite()) {
        return Err(bad("holds a value that is not finite".into()));
    }
    Ok(values)
}

/// The feed-forward [`crate::QNetwork`] (`agent.depth` ReLU layers, a linear head,
/// optionally the dueling one) in plain Rust: the same function of the same weights as
/// libtorch's, for acting only.
#[derive(Clone, Debug)]
pub struct Mlp {
    /// `fc1` … `fc<depth>`.
    layers: Vec<Linear>,
    head: Linear,
    /// V(s) of the dueling head.
    value: Option<Linear>,
    obs_dim: usize,
    symmetry: Option<Symmetry>,
}

impl Mlp {
    /// The online network of the checkpoint directory `dir`, shaped as `agent` says.
    ///
    /// # Errors
    /// A recurrent configuration, an unreadable file, or a tensor missing, of another
    /// shape or type, or not finite, by name.
    pub fn load(
        dir: &Path,
        agent: &AgentConfig,
        obs_dim: usize,
        n_actions: usize,
    ) -> Result<Self, PolicyError> {
        if agent.recurrent {
            return Err(PolicyError::Recurrent);
        }
        let path = dir.join("online.safetensors");
        let bytes = std::fs::read(&path).map_err(|e| PolicyError::Read {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        let tensors =
            safetensors::SafeTensors::deserialize(&bytes).map_err(|e| PolicyError::Read {
                path: path.clone(),
                reason: format!("not a safetensors file: {e}"),
            })?;
        let hidden = usize::try_from(agent.hidden).unwrap_or(0);
        let layer =
            |name: &str, from: usize, to: usize| Linear::read(&tensors, &path, name, from, to);
        let layers = (1..=agent.depth.max(1))
            .map(|k| {
                layer(
                    &format!("fc{k}"),
                    if k == 1 { obs_dim } else { hidden },
                    hidden,
                )
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            layers,
            head: layer("head", hidden, n_actions)?,
            value: agent
                .dueling
                .then(|| layer("value", hidden, 1))
                .transpose()?,
            obs_dim,
            symmetry: None,
        })
    }

    /// Act on ½ [Q(s, a) + Q(M s, M a)] (as the libtorch agent's `set_symmetry`).
    ///
    /// # Errors
    /// A symmetry of another width or action count.
    pub fn set_symmetry(&mut self, symmetry: Option<Symmetry>) -> Result<(), PolicyError> {
        if let Some(m) = &symmetry
            && (m.observation_dim() != self.obs_dim || m.n_actions() != self.head.bias.len())
        {
            return Err(PolicyError::Mirror(format!(
                "maps {} features and {} actions; the network has {} and {}",
                m.observation_dim(),
                m.n_actions(),
                self.obs_dim,
                self.head.bias.len()
            )));
        }
        self.symmetry = symmetry;
        Ok(())
    }

    /// Q `[A, n]` for the observations in the columns of `x` (`[D, n]`).
    fn forward(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let relu = |m: DMatrix<f64>| m.map(|v| v.max(0.0));
        let hidden = self
            .layers
            .iter()
            .fold(x.clone(), |x, layer| relu(layer.forward(&x)));
        let mut q = self.head.forward(&hidden);
        if let Some(value) = &self.value {
            // Dueling: V(s) + A(s, a) − mean_a' A(s, a').
            let v = value.forward(&hidden);
            for (j, mut column) in q.column_iter_mut().enumerate() {
                let shift = v[(0, j)] - column.mean();
                column.add_scalar_mut(shift);
            }
        }
        q
    }

    fn q_values_unmirrored(&self, observations: &[f32]) -> Vec<Vec<f32>> {
        let n = observations.len() / self.obs_dim.max(1);
        if n == 0 {
            return vec![];
        }
        // Row-major [n, D] is column-major [D, n].
        let x = DMatrix::from_column_slice(self.obs_dim, n, &observations[..n * self.obs_dim])
            .map(f64::from);
        let q = self.forward(&x);
        q.column_iter()
            .map(|c| c.iter().map(|&v| v as f32).collect())
            .collect()
    }
}

impl Policy for Mlp {
    fn memory_width(&self) -> usize {
        0
    }

    fn q_values_batch(&self, observations: &[f32], _memory: &mut [f32]) -> Vec<Vec<f32>> {
        let Some(m) = &self.symmetry else {
            return self.q_values_unmirrored(observations);
        };
        let n = observations.len() / self.obs_dim.max(1);
        let mut both = observations[..n * self.obs_dim].to_vec();
        both.extend(m.observations(&both));
        let q = self.q_values_unmirrored(&both);
        let (q, mirrored) = q.split_at(n);
        q.iter()
            .zip(mirrored)
            .map(|(q, qm)| m.average(q, qm))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A checkpoint directory holding `tensors` (name, shape, row-major values) as
    /// `online.safetensors`.
    fn write(dir: &Path, tensors: &[(&str, Vec<usize>, Vec<f32>)]) {
        let bytes: Vec<(String, Vec<u8>, Vec<usize>)> = tensors
            .iter()
            .map(|(n, shape, v)| {
                let b = v.iter().flat_map(|x| x.to_le_bytes()).collect();
                ((*n).to_string(), b, shape.clone())
            })
            .collect();
        let views: Vec<(String, safetensors::tensor::TensorView)> = bytes
            .iter()
            .map(|(n, b, shape)| {
                let view =
                    safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), b)
                        .unwrap();
                (n.clone(), view)
            })
            .collect();
        std::fs::create_dir_all(dir).unwrap();
        let file = safetensors::serialize(views, &None).unwrap();
        std::fs::write(dir.join("online.safetensors"), file).unwrap();
    }

    #[test]
    fn the_network_is_two_relu_layers_and_a_dueling_head_computed_by_hand() {
        let dir = std::env::temp_dir().join(format!("pernav-mlp-{}", std::process::id()));
        // 2 inputs, 2 hidden units, 3 actions.
        let tensors = vec![
            ("fc1.weight", vec![2, 2], vec![1.0, 0.0, 0.0, -1.0]),
            ("fc1.bias", vec![2], vec![0.0, 0.5]),
            ("fc2.weight", vec![2, 2], vec![1.0, 1.0, 2.0, 0.0]),
            ("fc2.bias", vec![2], vec![0.0, -1.0]),
            (
                "head.weight",
                vec![3, 2],
                vec![1.0, 0.0, 0.0, 1.0, 1.0, 1.0],
            ),
            ("head.bias", vec![3], vec![0.0, 0.0, -3.0]),
            ("value.weight", vec![1, 2], vec![0.5, 0.5]),
            ("value.bias", vec![1], vec![1.0]),
        ];
        write(&dir, &tensors);
        let config = AgentConfig {
            hidden: 2,
            ..AgentConfig::default()
        };
        // x = (2, 0.25): h1 = relu(2, 0.25) = (2, 0.25); h2 = relu(2.25, 3) = (2.25, 3).
        let plain = Mlp::load(&dir, &config, 2, 3).unwrap();
        let q = plain.q_values_batch(&[2.0, 0.25], &mut []);
        assert_eq!(q, vec![vec![2.25, 3.0, 2.25]]);
        // x = (-1, 1): h1 = relu(-1, -0.5) = 0; h2 = relu(0, -1) = 0; the biases alone.
        assert_eq!(
            plain.greedy_batch(&[2.0, 0.25, -1.0, 1.0], &mut []),
            vec![1, 1]
        );

        // Dueling: V = 0.5 · (2.25 + 3) + 1 = 3.625, A − mean A = (−0.25, 0.5, −0.25).
        let dueling = AgentConfig {
            dueling: true,
            ..config.clone()
        };
        let q = Mlp::load(&dir, &dueling, 2, 3)
            .unwrap()
            .q_values_batch(&[2.0, 0.25], &mut []);
        assert_eq!(q, vec![vec![3.375, 4.125, 3.375]]);

        // The mirror swaps the inputs and actions 0 ↔ 2: ½ [Q(s, a) + Q(M s, M a)].
        let mut mirrored = plain.clone();
        let m = Symmetry::new(vec![1, 0], vec![1.0, 1.0], vec![2, 1, 0]).unwrap();
        mirrored.set_symmetry(Some(m.clone())).unwrap();
        let q_m = plain.q_values_batch(&[0.25, 2.0], &mut []).remove(0);
        let expected = m.average(&[2.25, 3.0, 2.25], &q_m);
        assert_eq!(
            mirrored.q_values_batch(&[2.0, 0.25], &mut []),
            vec![expected]
        );
        let wide = Symmetry::new(vec![0, 1, 2], vec![1.0; 3], vec![2, 1, 0]).unwrap();
        assert!(mirrored.set_symmetry(Some(wide)).is_err());

        // Refused by name: a missing tensor, one of another shape, and a recurrent network.
        let e = Mlp::load(&dir, &config, 3, 3).unwrap_err().to_string();
        assert!(e.contains("fc1.weight") && e.contains("[2, 3]"), "{e}");
        let e = Mlp::load(&dir, &config, 2, 4).unwrap_err().to_string();
        assert!(e.contains("head.weight"), "{e}");
        let recurrent = AgentConfig {
            recurrent: true,
            ..config.clone()
        };
        assert!(matches!(
            Mlp::load(&dir, &recurrent, 2, 3),
            Err(PolicyError::Recurrent)
        ));
        write(&dir, &tensors[..5]);
        let e = Mlp::load(&dir, &config, 2, 3).unwrap_err().to_string();
        assert!(e.contains("head.bias") && e.contains("missing"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_masked_argmax_skips_the_masked_best() {
        let q = [1.0, 5.0, 3.0];
        assert_eq!(argmax(&q), 1);
        assert_eq!(argmax_within(&q, &[true, false, true]), 2);
        assert_eq!(argmax_within(&q, &[true, true, true]), 1);
        assert_eq!(argmax_within(&q, &[false, false, false]), 1);
    }
}
