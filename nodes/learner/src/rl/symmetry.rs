//! A symmetry of the task: a signed permutation of the observation and a permutation of
//! the actions under which the optimal Q-function is unchanged, Q*(s, a) = Q*(M s, M a).
//! Navigation is left-right symmetric (mirror the world about the robot's heading and a
//! left turn becomes a right one), but a trained network is not: a small bias toward one
//! side is enough to take the long way round when the goal is nearly behind. Acting on
//! ½ [Q(s, a) + Q(M s, M a)] cancels any such bias exactly (test-time augmentation).

/// `mirrored[i] = sign[i] · x[source[i]]`, and action `a` mirrors to `actions[a]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Symmetry {
    source: Vec<usize>,
    sign: Vec<f32>,
    actions: Vec<i64>,
}

/// Why maps are not a symmetry.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum SymmetryError {
    #[error("the observation map has {sources} sources and {signs} signs")]
    Lengths { sources: usize, signs: usize },
    #[error("{what} map is not an involution (mirroring twice must give the input back)")]
    NotInvolution { what: &'static str },
    #[error("observation signs must be 1 or -1")]
    BadSign,
}

impl Symmetry {
    /// # Errors
    /// Maps of unequal length, out of range, or not their own inverse.
    pub fn new(
        source: Vec<usize>,
        sign: Vec<f32>,
        actions: Vec<i64>,
    ) -> Result<Self, SymmetryError> {
        if source.len() != sign.len() {
            return Err(SymmetryError::Lengths {
                sources: source.len(),
                signs: sign.len(),
            });
        }
        if sign.iter().any(|&s| s != 1.0 && s != -1.0) {
            return Err(SymmetryError::BadSign);
        }
        let n = source.len();
        let involution = source
            .iter()
            .enumerate()
            .all(|(i, &j)| j < n && source[j] == i && sign[j] == sign[i]);
        if !involution {
            return Err(SymmetryError::NotInvolution {
                what: "the observation",
            });
        }
        let k = actions.len() as i64;
        let involution = actions.iter().enumerate().all(|(a, &b)| {
            (0..k).contains(&b) && usize::try_from(b).is_ok_and(|b| actions[b] == a as i64)
        });
        if !involution {
            return Err(SymmetryError::NotInvolution { what: "the action" });
        }
        Ok(Self {
            source,
            sign,
            actions,
        })
    }

    /// Width of the observation it maps.
    pub fn observation_dim(&self) -> usize {
        self.source.len()
    }

    /// Number of actions it maps.
    pub fn n_actions(&self) -> usize {
        self.actions.len()
    }

    /// M s for each row of `observations` (`[n · dim]`; a partial last row is left out).
    pub fn observations(&self, observations: &[f32]) -> Vec<f32> {
        observations
            .chunks_exact(self.source.len().max(1))
            .flat_map(|row| {
                self.source
                    .iter()
                    .zip(&self.sign)
                    .map(|(&j, &s)| s * row[j])
            })
            .collect()
    }

    /// M a.
    pub fn action(&self, action: i64) -> i64 {
        usize::try_from(action)
            .ok()
            .and_then(|a| self.actions.get(a).copied())
            .unwrap_or(action)
    }

    /// ½ [Q(s, a) + Q(M s, M a)] from the rows of Q(s, ·) and of Q(M s, ·).
    pub fn average(&self, q: &[f32], q_mirrored: &[f32]) -> Vec<f32> {
        (0..q.len())
            .map(|a| 0.5 * (q[a] + q_mirrored[self.action(a as i64) as usize]))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_that_are_not_their_own_inverse_are_refused() {
        assert!(Symmetry::new(vec![1, 0, 2], vec![1.0, 1.0, -1.0], vec![2, 1, 0]).is_ok());
        assert_eq!(
            Symmetry::new(vec![1, 2, 0], vec![1.0; 3], vec![0]),
            Err(SymmetryError::NotInvolution {
                what: "the observation"
            })
        );
        assert_eq!(
            Symmetry::new(vec![1, 0], vec![1.0, -1.0], vec![0]),
            Err(SymmetryError::NotInvolution {
                what: "the observation"
            })
        );
        assert_eq!(
            Symmetry::new(vec![0], vec![1.0], vec![1, 2, 0]),
            Err(SymmetryError::NotInvolution { what: "the action" })
        );
        assert_eq!(
            Symmetry::new(vec![0], vec![0.5], vec![0]),
            Err(SymmetryError::BadSign)
        );
    }

    #[test]
    fn the_average_is_the_same_for_a_state_and_its_mirror() {
        let m = Symmetry::new(vec![1, 0, 2], vec![1.0, 1.0, -1.0], vec![2, 1, 0]).unwrap();
        assert_eq!(
            m.observations(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
            vec![2.0, 1.0, -3.0, 5.0, 4.0, -6.0]
        );
        let (q, qm) = ([1.0, 2.0, 4.0], [8.0, 16.0, 32.0]);
        assert_eq!(m.average(&q, &qm), vec![16.5, 9.0, 6.0]);
        // Swapped, the mirror's average is the same values, actions mirrored.
        assert_eq!(m.average(&qm, &q), vec![6.0, 9.0, 16.5]);
    }
}
