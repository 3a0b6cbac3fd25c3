//! Issue 42: the plain-Rust policy of `pernav_drive` (no libtorch) chooses what libtorch's
//! agent chooses. Every shipped feed-forward policy drives its own world in-process under
//! libtorch, and at each of at least 10,000 observations along the way the plain-Rust
//! network (the same checkpoint, read by `checkpoint::load_mlp`) picks an action, unmasked
//! and under the shield's mask, beside libtorch's on the batch (as eval runs it) and on the
//! observation alone (as `learner drive` runs it).
//!
//! The two sum in f32 and f64 in orders of their own, so where two actions' Q-values tie to
//! within a few units in the last place the choice is rounding's: libtorch itself then
//! picks differently on a batch and on the row alone. Such ties are counted and bounded;
//! every other choice must be the same.

use std::{
    cell::RefCell,
    path::{Path, PathBuf},
};

use learner::{Agent, Mlp, Policy, checkpoint, eval, rl::policy::argmax_within};

/// The shipped policies (`results/*/<name>`), the mirrored ones and the old-format ones
/// (no `agent.hidden` in their state) among them.
const SHIPPED: &[&str] = &[
    "table2/ddqn_per_paper",
    "table2-wheels/ddqn_per_paper",
    "generalisation/ddqn_per_gen",
    "generalisation-400k/ddqn_per_gen",
    "generalisation-mirror/ddqn_per_gen_mirror",
    "generalisation-wheels/ddqn_per_gen_wheels",
    "mapless/ddqn_per_mapless",
    "mapless-paper/ddqn_per_mapless",
    "mapless-wheels/ddqn_per_mapless",
    "movers/ddqn_per_movers",
    "movers/ddqn_per_movers_late_shield",
    "movers-wheels/ddqn_per_movers_wheels",
    "movers-wheels/ddqn_per_movers_wheels_lds01_training",
    "crowds/ddqn_per_crowds",
];

const OBSERVATIONS: usize = 10_000;

/// Ties: Q-values within this many units in the last place of f32.
const TIE_ULPS: f32 = 4.0;

fn committed(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../results")
        .join(name)
}

fn tied(q: &[f32], a: i64, b: i64) -> bool {
    let (x, y) = (q[a as usize], q[b as usize]);
    (x - y).abs() <= TIE_ULPS * f32::EPSILON * x.abs().max(y.abs())
}

#[derive(Default)]
struct Tally {
    seen: usize,
    /// Choices that differ where libtorch's values tie, and where they do not.
    ties: usize,
    other: Vec<String>,
    /// Where libtorch on the batch and on the row alone choose differently.
    torch_self: usize,
    largest_gap: f32,
}

/// Acts as libtorch's agent does on the batch and checks the others on every row.
struct Parity<'a> {
    torch: &'a Agent,
    native: &'a Mlp,
    tally: RefCell<Tally>,
}

impl Policy for Parity<'_> {
    fn memory_width(&self) -> usize {
        0
    }

    fn q_values_batch(&self, observations: &[f32], memory: &mut [f32]) -> Vec<Vec<f32>> {
        self.torch.q_values_batch(observations, memory)
    }

    fn greedy_batch_within(
        &self,
        observations: &[f32],
        _memory: &mut [f32],
        allowed: Option<&[Vec<bool>]>,
    ) -> Vec<i64> {
        let batch = self.torch.q_values_batch(observations, &mut []);
        let native = self.native.q_values_batch(observations, &mut []);
        assert_eq!(batch.len(), native.len());
        let dim = observations.len() / batch.len().max(1);
        let all = vec![true; batch.first().map_or(0, Vec::len)];
        let mut tally = self.tally.borrow_mut();
        let mut chosen = vec![];
        for (i, (b, n)) in batch.iter().zip(&native).enumerate() {
            let row = &observations[i * dim..(i + 1) * dim];
            let alone = self.torch.q_values_batch(row, &mut []).remove(0);
            for (x, y) in b.iter().zip(n) {
                tally.largest_gap = tally.largest_gap.max((x - y).abs());
            }
            let mask = allowed.and_then(|m| m.get(i)).unwrap_or(&all);
            for mask in [&all, mask] {
                let mine = argmax_within(n, mask);
                if argmax_within(b, mask) != argmax_within(&alone, mask) {
                    tally.torch_self += 1;
                }
                for torch in [b, &alone] {
                    let theirs = argmax_within(torch, mask);
                    if theirs == mine {
                        continue;
                    }
                    if tied(torch, theirs, mine) {
                        tally.ties += 1;
                    } else {
                        tally.other.push(format!(
                            "libtorch {theirs} (Q {} vs {}), plain Rust {mine} (Q {} vs {}) on {row:?}",
                            torch[theirs as usize], torch[mine as usize], n[theirs as usize], n[mine as usize]
                        ));
                    }
                }
            }
            chosen.push(argmax_within(b, mask));
            tally.seen += 1;
        }
        chosen
    }
}

// The shipped policies in two halves, which the test harness runs side by side.
#[test]
fn the_plain_rust_policy_chooses_libtorchs_action_on_10000_observations_of_the_first_shipped_policies()
 {
    check(&SHIPPED[..SHIPPED.len() / 2]);
}

#[test]
fn the_plain_rust_policy_chooses_libtorchs_action_on_10000_observations_of_the_other_shipped_policies()
 {
    check(&SHIPPED[SHIPPED.len() / 2..]);
}

fn check(policies: &[&str]) {
    for name in policies {
        let dir = committed(name);
        let (agent, config) = checkpoint::load_agent(&dir, tch::Device::Cpu).unwrap();
        let (native, native_config) = checkpoint::load_mlp(&dir).unwrap();
        assert_eq!(native_config, config, "{name}: the same configuration");
        assert_eq!(agent.mirrored(), config.agent.mirror, "{name}");
        let parity = Parity {
            torch: &agent,
            native: &native,
            tally: RefCell::new(Tally::default()),
        };
        let mut envs = config.inproc_envs().unwrap();
        // Rounds of 40 trials, each on seeds of its own, until enough observations were seen.
        let mut round = 0;
        while parity.tally.borrow().seen < OBSERVATIONS {
            eval::evaluate(&parity, &config, &mut envs, 40, 4200 + round, 0, |_| {}).unwrap();
            round += 1;
        }
        let t = parity.tally.into_inner();
        eprintln!(
            "{name}: {} observations (mirror {}), largest |ΔQ| {:.1e}; choices apart at ties {}, \
             elsewhere {}; libtorch apart from itself (batch vs row) {}",
            t.seen,
            config.agent.mirror,
            t.largest_gap,
            t.ties,
            t.other.len(),
            t.torch_self,
        );
        assert!(
            t.other.is_empty(),
            "{name}: {} choices differ where libtorch's Q-values do not tie; the first: {}",
            t.other.len(),
            t.other[0]
        );
        // Four comparisons an observation (two masks, batch and row): ties stay rare.
        assert!(
            t.ties * 1000 <= t.seen,
            "{name}: {} ties in {}",
            t.ties,
            t.seen
        );
        assert!(t.largest_gap < 1e-3, "{name}: |ΔQ| {}", t.largest_gap);
    }
}

#[test]
fn a_recurrent_checkpoint_or_wrong_weights_are_refused_by_name() {
    let dir = std::env::temp_dir().join(format!("pernav-parity-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let source = committed("table2/ddqn_per_paper");
    let state = std::fs::read_to_string(source.join("state.json")).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&state).unwrap();
    json["config"]["agent"]["recurrent"] = serde_json::Value::Bool(true);
    std::fs::write(dir.join("state.json"), json.to_string()).unwrap();
    std::fs::copy(
        source.join("online.safetensors"),
        dir.join("online.safetensors"),
    )
    .unwrap();
    let e = checkpoint::load_mlp(&dir).unwrap_err().to_string();
    assert!(
        e.contains("config.agent.recurrent") && e.contains("libtorch"),
        "{e}"
    );

    // A 256-wide network where the configuration says 512: the tensor is named.
    json["config"]["agent"]["recurrent"] = serde_json::Value::Bool(false);
    json["config"]["agent"]["hidden"] = serde_json::json!(256);
    std::fs::write(dir.join("state.json"), json.to_string()).unwrap();
    let e = checkpoint::load_mlp(&dir).unwrap_err().to_string();
    assert!(e.contains("fc1.weight") && e.contains("[256"), "{e}");

    // No weights at all.
    std::fs::remove_file(dir.join("online.safetensors")).unwrap();
    let e = checkpoint::load_mlp(&dir).unwrap_err().to_string();
    assert!(e.contains("online.safetensors"), "{e}");
    // Not a safetensors file.
    std::fs::write(dir.join("online.safetensors"), b"not a tensor file").unwrap();
    let e = checkpoint::load_mlp(&dir).unwrap_err().to_string();
    assert!(e.contains("not a safetensors file"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
