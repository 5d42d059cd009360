//! Export: a run's trained network to `policy-core`'s int8 model file (the robot's format) and to
//! float safetensors that PyTorch loads (`safetensors.torch.load_file`).
//!
//! The integer activation scales are calibrated on states from the run's own scenario: the trained
//! policy is rolled out (epsilon 0.1, so the states also cover a few off-policy turns) for a few
//! seeded episodes and every raw state it sees is a calibration state.

use std::collections::HashMap;
use std::convert::Infallible;
use std::path::{Path, PathBuf};

use policy_core::net::{FloatHead, FloatNetwork, HIDDEN1, HIDDEN2};
use policy_core::{
    HISTORY_STATE_LEN, MOTION_COMMANDS_STATE_LEN, MOTION_STATE_LEN, N_ACTIONS, Normalisation,
    STATE_LEN, StateLayout,
};
use rand::SeedableRng;
use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use sim_host::Observation;
use sim_host::rollout::{Command, Event, episode_seed, run_episode};

use crate::checkpoint::write_atomically;
use crate::input::NetInput;
use crate::nets::{NetKind, QNet};
use crate::train::{TrainError, load_online, make_env};

/// An export that could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// The run (its configuration, checkpoint or scenario) could not be loaded.
    #[error(transparent)]
    Load(#[from] TrainError),
    /// policy-core's writer refused the network.
    #[error("run {path}: model writer refused the network: {reason}")]
    Writer {
        /// The run.
        path: String,
        /// The writer's message.
        reason: String,
    },
    /// An output file or folder could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: String,
        /// The error.
        source: std::io::Error,
    },
}

/// Seed offset of calibration rollouts (kept apart from training and evaluation seeds).
pub const CALIBRATION_SEED: u64 = 0xCA11_B8A7;

/// What an export wrote.
#[derive(Clone, Debug)]
pub struct ExportSummary {
    /// The int8 model.
    pub model: PathBuf,
    /// The float weights.
    pub safetensors: PathBuf,
    /// Calibration states used.
    pub calibration_states: usize,
    /// Size of the model file, bytes.
    pub model_bytes: usize,
    /// The state the model takes.
    pub layout: StateLayout,
}

/// The float weights path that goes with a model path: same stem, `.safetensors`.
pub fn safetensors_path(model: &Path) -> PathBuf {
    model.with_extension("safetensors")
}

/// The `policy-core` float network holding `net`'s parameters (`N`: its input width).
///
/// # Panics
/// If `net` does not take states of `N` values.
pub fn float_network<const N: usize>(net: &QNet) -> FloatNetwork<N> {
    assert_eq!(net.inputs(), N, "the network's input width");
    let v = net.to_vec();
    from_named(net.kind(), &split(net.kind(), N, &v))
}

fn split(kind: NetKind, inputs: usize, v: &[f32]) -> HashMap<&'static str, &[f32]> {
    let mut out = HashMap::new();
    let mut at = 0;
    for (name, shape) in kind.layout(inputs) {
        let n: usize = shape.iter().product();
        out.insert(name, &v[at..at + n]);
        at += n;
    }
    out
}

fn rows<const C: usize, const R: usize>(v: &[f32]) -> [[f32; C]; R] {
    core::array::from_fn(|r| core::array::from_fn(|c| v[r * C + c]))
}

fn arr<const N: usize>(v: &[f32]) -> [f32; N] {
    core::array::from_fn(|i| v[i])
}

fn from_named<const N: usize>(kind: NetKind, p: &HashMap<&str, &[f32]>) -> FloatNetwork<N> {
    let head = match kind {
        NetKind::Plain => FloatHead::Plain {
            wq: rows::<HIDDEN2, N_ACTIONS>(p["wq"]),
            bq: arr(p["bq"]),
        },
        NetKind::Dueling => FloatHead::Dueling {
            wv: arr(p["wv"]),
            bv: p["bv"][0],
            wa: rows::<HIDDEN2, N_ACTIONS>(p["wa"]),
            ba: arr(p["ba"]),
        },
    };
    FloatNetwork {
        w1: rows::<N, HIDDEN1>(p["w1"]),
        b1: arr(p["b1"]),
        w2: rows::<HIDDEN1, HIDDEN2>(p["w2"]),
        b2: arr(p["b2"]),
        head,
    }
}

/// Raw states (of `N` values, the network's layout) from rolling out `net` in `env` for
/// `episodes` seeded episodes: every state the policy acts on.
pub fn calibration_states<const N: usize>(
    net: &QNet,
    env: &mut sim_host::Env,
    episodes: u32,
) -> Vec<[f32; N]> {
    let layout = StateLayout::from_len(N).expect("a state layout's length");
    let mut input = NetInput::new(layout);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(CALIBRATION_SEED);
    let mut states = Vec::new();
    for episode in 0..episodes {
        input.reset();
        let epsilon_greedy = |obs: &Observation| {
            let raw: [f32; N] = input.raw(obs).try_into().expect("the layout's length");
            states.push(raw);
            let action = if rand::RngExt::random::<f64>(&mut rng) < 0.1 {
                rand::RngExt::random_range(&mut rng, 0..N_ACTIONS)
            } else {
                net.greedy(&input.normalise(&raw))
            };
            input.record_command(action);
            Ok::<_, Infallible>(Command::Action(action))
        };
        let seed = episode_seed(CALIBRATION_SEED, episode);
        let Ok(_) = run_episode(env, episode, seed, epsilon_greedy, |_: Event<'_>| Ok(()));
    }
    states
}

/// Exports `run`'s latest checkpoint to `model` (policy-core format) and its `.safetensors`
/// sibling (f32).
pub fn export(run: &Path, model: &Path, episodes: u32) -> Result<ExportSummary, ExportError> {
    let (config, net) = load_online(run)?;
    tch::set_num_threads(config.threads as i32);
    match config.state {
        StateLayout::Paper => export_n::<STATE_LEN>(run, model, episodes, &config, &net),
        StateLayout::History => export_n::<HISTORY_STATE_LEN>(run, model, episodes, &config, &net),
        StateLayout::Motion => export_n::<MOTION_STATE_LEN>(run, model, episodes, &config, &net),
        StateLayout::MotionCommands => {
            export_n::<MOTION_COMMANDS_STATE_LEN>(run, model, episodes, &config, &net)
        }
    }
}

/// [`export`] for a network on states of `N` values.
fn export_n<const N: usize>(
    run: &Path,
    model: &Path,
    episodes: u32,
    config: &crate::config::TrainConfig,
    net: &QNet,
) -> Result<ExportSummary, ExportError> {
    let mut env = make_env(config)?;
    let norm = Normalisation::<N>::default_for_lds01();
    let calibration = calibration_states::<N>(net, &mut env, episodes);
    let float = float_network::<N>(net);
    let provenance = format!(
        "trainer-host {} {} scenario={} seed={} episodes={}",
        env!("CARGO_PKG_VERSION"),
        config.algo,
        config.scenario,
        config.seed,
        config.episodes
    );
    let meta = policy_core::writer::ModelMeta {
        actions: env.params().actions,
        control_period: env.params().control_period,
        provenance: &provenance,
    };
    let bytes =
        policy_core::writer::write_model(&float, &norm, &calibration, &meta).map_err(|e| {
            ExportError::Writer {
                path: run.display().to_string(),
                reason: e.to_string(),
            }
        })?;
    if let Some(dir) = model.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| ExportError::Io {
            path: dir.display().to_string(),
            source,
        })?;
    }
    write_atomically(model, &bytes).map_err(|source| ExportError::Io {
        path: model.display().to_string(),
        source,
    })?;
    let st_path = safetensors_path(model);
    let st = float_safetensors(net, &norm, &provenance);
    write_atomically(&st_path, &st).map_err(|source| ExportError::Io {
        path: st_path.display().to_string(),
        source,
    })?;
    Ok(ExportSummary {
        model: model.to_path_buf(),
        safetensors: st_path,
        calibration_states: calibration.len(),
        model_bytes: bytes.len(),
        layout: config.state,
    })
}

/// The network as safetensors: tensors `w1 b1 w2 b2` and `wq bq` or `wv bv wa ba` in
/// `nn.Linear` shapes, `norm_scale` and `norm_offset` (the input normalisation
/// `x * scale + offset`); metadata `head` and `provenance`.
pub fn float_safetensors<const N: usize>(
    net: &QNet,
    norm: &Normalisation<N>,
    provenance: &str,
) -> Vec<u8> {
    let v = net.to_vec();
    let named = split(net.kind(), net.inputs(), &v);
    let mut owned: Vec<(String, Vec<usize>, Vec<u8>)> = net
        .kind()
        .layout(net.inputs())
        .into_iter()
        .map(|(name, shape)| {
            let bytes = named[name].iter().flat_map(|x| x.to_le_bytes()).collect();
            (name.to_string(), shape, bytes)
        })
        .collect();
    for (name, values) in [("norm_scale", &norm.scale), ("norm_offset", &norm.offset)] {
        let bytes = values.iter().flat_map(|x| x.to_le_bytes()).collect();
        owned.push((name.to_string(), vec![N], bytes));
    }
    let views: Vec<(String, TensorView<'_>)> = owned
        .iter()
        .map(|(n, s, b)| {
            (
                n.clone(),
                TensorView::new(Dtype::F32, s.clone(), b).expect("sizes match"),
            )
        })
        .collect();
    let mut meta = HashMap::new();
    meta.insert("head".to_string(), net.kind().name().to_string());
    meta.insert("provenance".to_string(), provenance.to_string());
    safetensors::serialize(views, Some(meta)).expect("safetensors serialises")
}

/// Reads float weights written by [`float_safetensors`] for states of `N` values (an error names
/// the tensor whose shape is another layout's).
pub fn read_float_safetensors<const N: usize>(
    path: &Path,
) -> Result<(FloatNetwork<N>, Normalisation<N>), String> {
    let shown = path.display();
    let bytes = std::fs::read(path).map_err(|e| format!("{shown}: {e}"))?;
    let file = SafeTensors::deserialize(&bytes).map_err(|e| format!("{shown}: {e}"))?;
    let (_, header) = SafeTensors::read_metadata(&bytes).map_err(|e| format!("{shown}: {e}"))?;
    let head = header
        .metadata()
        .as_ref()
        .and_then(|m| m.get("head"))
        .and_then(|h| NetKind::from_name(h))
        .ok_or_else(|| format!("{shown}: no head in the metadata"))?;
    let mut values: HashMap<&str, Vec<f32>> = HashMap::new();
    let mut want: Vec<(&str, Vec<usize>)> = head.layout(N);
    want.push(("norm_scale", vec![N]));
    want.push(("norm_offset", vec![N]));
    for (name, shape) in want {
        let t = file
            .tensor(name)
            .map_err(|_| format!("{shown}: no tensor {name}"))?;
        if t.dtype() != Dtype::F32 || t.shape() != shape.as_slice() {
            return Err(format!(
                "{shown}: tensor {name} is {:?} {:?}",
                t.dtype(),
                t.shape()
            ));
        }
        let v = t
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        values.insert(name, v);
    }
    let named: HashMap<&str, &[f32]> = values.iter().map(|(k, v)| (*k, v.as_slice())).collect();
    let norm = Normalisation {
        scale: arr(named["norm_scale"]),
        offset: arr(named["norm_offset"]),
    };
    Ok((from_named(head, &named), norm))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use tch::Tensor;

    /// The exported f32 network (directly and through the safetensors file) computes what the
    /// trained `QNet` computes, for both heads: the parameter names and layouts line up.
    #[test]
    fn exported_network_matches_the_trained_one() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for kind in [NetKind::Plain, NetKind::Dueling] {
            let net = QNet::new(kind, STATE_LEN, &mut rng);
            let norm = Normalisation::default_for_lds01();
            let bytes = float_safetensors(&net, &norm, "test");
            let path = std::env::temp_dir().join(format!(
                "export-test-{}-{}.safetensors",
                std::process::id(),
                kind.name()
            ));
            std::fs::write(&path, &bytes).unwrap();
            let (read, read_norm) = read_float_safetensors::<STATE_LEN>(&path).unwrap();
            let other = read_float_safetensors::<HISTORY_STATE_LEN>(&path).unwrap_err();
            assert!(other.contains("tensor w1 is F32 [64, 28]"), "{other}");
            std::fs::remove_file(&path).unwrap();
            assert_eq!(read_norm, norm);
            assert_eq!(read, float_network::<STATE_LEN>(&net));
            for _ in 0..20 {
                let raw: [f32; STATE_LEN] =
                    core::array::from_fn(|_| rand::RngExt::random_range(&mut rng, 0.0..3.5));
                let x = norm.apply(&raw);
                let q = net.forward(&Tensor::from_slice(&x).view([1, STATE_LEN as i64]));
                let mut want = [0.0f32; N_ACTIONS];
                q.copy_data(&mut want, N_ACTIONS);
                let got = read.forward(&norm, &raw);
                for a in 0..N_ACTIONS {
                    assert!(
                        (got[a] - want[a]).abs() < 1e-4,
                        "{kind:?}: {got:?} vs {want:?}"
                    );
                }
            }
        }
    }
}
