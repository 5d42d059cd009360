//! `turtlenav._turtlenav`: the Rust half of the `turtlenav` Python package (py/python/turtlenav
//! is the other half: the Gymnasium classes, which call these).
//!
//! - [`Simulator`]: one sim-host [`Env`] with Gymnasium's seeding rule (below); `step` returns
//!   Gymnasium's 5-tuple built here, so a Python step costs one call.
//! - [`VectorSimulator`]: sim-host's [`VecEnv`] (its worker threads step with the GIL released)
//!   with Gymnasium's next-step autoreset.
//! - [`Policy`]: an exported `.postcard` model run by policy-core, the robot's integer code.
//!
//! # Seeds
//! `reset(seed)` starts episode 0 of run seed `seed`; each `reset(None)` after it starts the next
//! episode. Episode `k` of run seed `s` is the world of sim-host's
//! [`episode_seed`]`(s, k)`, the same world as episode `k` of `trainer-host train --seed s`.
//! An environment reset with `None` before any seed draws its run seed from the OS's entropy.

use std::collections::hash_map::RandomState;
use std::hash::BuildHasher;
use std::sync::Mutex;

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use numpy::{PyArrayMethods, PyUntypedArrayMethods};
use policy_core::{Model, N_ACTIONS, STATE_LEN};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sim_host::goals::admissible_grid;
use sim_host::rollout::episode_seed;
use sim_host::{Env, EnvParams, GoalRule, Observation, Scenario, Step, VecEnv, load_scenario};

/// Gymnasium's seeding rule for one environment (module docs, "Seeds").
#[derive(Clone, Copy, Debug)]
struct EpisodeSeeds {
    run_seed: u64,
    /// The episode started by the last reset; `None` before the first.
    episode: Option<u32>,
}

impl EpisodeSeeds {
    fn from_entropy() -> Self {
        Self {
            run_seed: RandomState::new().hash_one(std::process::id()),
            episode: None,
        }
    }

    /// The environment seed of the episode a `reset(seed)` starts.
    fn next(&mut self, seed: Option<u64>) -> u64 {
        let episode = match seed {
            Some(s) => {
                self.run_seed = s;
                0
            }
            None => self.episode.map_or(0, |e| e.wrapping_add(1)),
        };
        self.episode = Some(episode);
        episode_seed(self.run_seed, episode)
    }
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The scenario (a built-in name or a TOML path) and the parameters (JSON of sim-host's
/// `EnvParams`, every field optional; `None`: all defaults).
fn load(scenario: &str, params_json: Option<&str>) -> PyResult<(Scenario, EnvParams)> {
    let scenario = load_scenario(scenario).map_err(value_error)?;
    let params = match params_json {
        None => EnvParams::default(),
        Some(json) => serde_json::from_str(json)
            .map_err(|e| PyValueError::new_err(format!("env parameters: {e}")))?,
    };
    params
        .validate()
        .map_err(|e| PyValueError::new_err(format!("env parameters: {e}")))?;
    Ok((scenario, params))
}

/// No goal can be farther from the robot than this (m): the farthest goal the scenario can draw
/// from the start, plus the longest path an episode can drive (`max_steps` periods at full speed).
fn goal_distance_bound(env: &Env) -> f32 {
    let scenario = env.scenario();
    let start = scenario.robot.start;
    let goals = match &scenario.goals {
        GoalRule::Grid { .. } => admissible_grid(&scenario.goals, &scenario.obstacles),
        GoalRule::List { x, y, .. } => x.iter().zip(y).map(|(&x, &y)| [x, y]).collect(),
    };
    let farthest = match &scenario.drawn {
        // Each episode draws its room: any two points of the largest room.
        Some(drawn) => drawn.room[1].hypot(drawn.room[1]),
        None => goals
            .iter()
            .map(|g| (g[0] - start.x).hypot(g[1] - start.y))
            .fold(0.0f32, f32::max),
    };
    let p = env.params();
    farthest + p.max_steps as f32 * p.control_period * p.actions.linear.abs()
}

fn action_index(action: i64) -> PyResult<usize> {
    usize::try_from(action)
        .ok()
        .filter(|&a| a < N_ACTIONS)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "action {action} is not one of 0..{N_ACTIONS} (paper Table 1)"
            ))
        })
}

impl InfoRow {
    fn of_step(s: &Step) -> Self {
        let i = &s.info;
        Self {
            goal_reached: i.goal_reached,
            collision: i.collision,
            goal_distance: i.distance.into(),
            x: i.pose.x.into(),
            y: i.pose.y.into(),
            yaw: i.pose.yaw.into(),
            odom_x: s.obs.odom.x.into(),
            odom_y: s.obs.odom.y.into(),
            odom_yaw: s.obs.odom.yaw.into(),
            reward_yaw: i.terms.yaw.into(),
            reward_distance: i.terms.distance.into(),
            reward_obstacle: i.terms.obstacle.into(),
            reward_terminal: i.terms.terminal.into(),
            step: i.step.into(),
            goals: i.goals.into(),
        }
    }

    fn of_reset(obs: &Observation) -> Self {
        Self {
            goal_distance: obs.state[policy_core::state::IDX_GOAL_DISTANCE].into(),
            x: obs.pose.x.into(),
            y: obs.pose.y.into(),
            yaw: obs.pose.yaw.into(),
            odom_x: obs.odom.x.into(),
            odom_y: obs.odom.y.into(),
            odom_yaw: obs.odom.yaw.into(),
            ..Self::default()
        }
    }
}

/// The info keys, written once: `InfoRow` (one environment's info: a step's, or a reset's with the
/// step terms zero), its dict, and `InfoColumns`, Gymnasium's vector info as `SyncVectorEnv`
/// builds it: per key an array over the environments and a `_key` mask. Every environment reports
/// every key, so every mask is all true, and one read-only mask array serves all keys. The arrays
/// are allocated first and filled later, so a vector step can allocate them while its worker
/// threads step.
macro_rules! info_keys {
    ($($field:ident: $t:ty),* $(,)?) => {
        #[derive(Clone, Copy, Debug, Default)]
        struct InfoRow {
            $($field: $t,)*
        }

        impl InfoRow {
            fn to_dict<'py>(self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                let d = PyDict::new(py);
                $(d.set_item(intern!(py, stringify!($field)), self.$field)?;)*
                Ok(d)
            }
        }

        struct InfoColumns<'py> {
            $($field: Bound<'py, PyArray1<$t>>,)*
        }

        impl<'py> InfoColumns<'py> {
            fn new(py: Python<'py>, n: usize) -> Self {
                Self { $($field: PyArray1::zeros(py, n, false),)* }
            }

            fn into_dict(self, py: Python<'py>, rows: &[InfoRow]) -> PyResult<Bound<'py, PyDict>> {
                let d = PyDict::new(py);
                let mask = PyArray1::from_slice(py, &vec![true; rows.len()]);
                mask.readwrite().make_nonwriteable();
                $(
                    fill(&self.$field, rows.iter().map(|r| r.$field))?;
                    d.set_item(intern!(py, stringify!($field)), self.$field)?;
                    d.set_item(intern!(py, concat!("_", stringify!($field))), &mask)?;
                )*
                Ok(d)
            }
        }
    };
}

info_keys!(
    goal_reached: bool,
    collision: bool,
    goal_distance: f64,
    x: f64,
    y: f64,
    yaw: f64,
    odom_x: f64,
    odom_y: f64,
    odom_yaw: f64,
    reward_yaw: f64,
    reward_distance: f64,
    reward_obstacle: f64,
    reward_terminal: f64,
    step: i64,
    goals: i64,
);

/// Writes `values` into an array that [`BatchArrays::new`] made in this call.
fn fill<T: numpy::Element>(
    array: &Bound<'_, PyArray1<T>>,
    values: impl Iterator<Item = T>,
) -> PyResult<()> {
    // SAFETY: the array was allocated by this module during this call and no Python code has
    // seen it yet, so nothing else can read or write its memory (it is contiguous: we made it).
    // NumPy's run-time borrow flags would cost ~800 instructions per array, 14k per vector step.
    let slice = unsafe { array.as_slice_mut() }.map_err(value_error)?;
    for (d, v) in slice.iter_mut().zip(values) {
        *d = v;
    }
    Ok(())
}

/// The arrays a vector step returns (see [`InfoColumns`]).
struct BatchArrays<'py> {
    states: Bound<'py, PyArray2<f32>>,
    rewards: Bound<'py, PyArray1<f64>>,
    terminated: Bound<'py, PyArray1<bool>>,
    truncated: Bound<'py, PyArray1<bool>>,
    info: InfoColumns<'py>,
}

impl<'py> BatchArrays<'py> {
    fn new(py: Python<'py>, n: usize) -> Self {
        Self {
            states: PyArray2::zeros(py, [n, STATE_LEN], false),
            rewards: PyArray1::zeros(py, n, false),
            terminated: PyArray1::zeros(py, n, false),
            truncated: PyArray1::zeros(py, n, false),
            info: InfoColumns::new(py, n),
        }
    }

    /// Fills the arrays with one row per environment: its observation, reward, flags and info.
    fn into_batch(
        self,
        py: Python<'py>,
        rows: &[(&Observation, f64, bool, bool, InfoRow)],
    ) -> PyResult<Batch<'py>> {
        // SAFETY: as in `fill`: made by `new` in this call, not yet seen by Python.
        let states = unsafe { self.states.as_slice_mut() }.map_err(value_error)?;
        for (dst, (obs, ..)) in states.chunks_exact_mut(STATE_LEN).zip(rows) {
            dst.copy_from_slice(&obs.state);
        }
        fill(&self.rewards, rows.iter().map(|r| r.1))?;
        fill(&self.terminated, rows.iter().map(|r| r.2))?;
        fill(&self.truncated, rows.iter().map(|r| r.3))?;
        let info: Vec<InfoRow> = rows.iter().map(|r| r.4).collect();
        Ok((
            self.states,
            self.rewards,
            self.terminated,
            self.truncated,
            self.info.into_dict(py, &info)?,
        ))
    }
}

fn state_array<'py>(py: Python<'py>, obs: &Observation) -> Bound<'py, PyArray1<f32>> {
    PyArray1::from_slice(py, &obs.state)
}

/// `env` drawn by sim-host's `render_frame` as a `(side, side, 3)` uint8 array; the side is read
/// off the pixels (the renderer may enlarge a tiny `size`).
fn frame_array<'py>(py: Python<'py>, env: &Env, size: u32) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let pixels = sim_host::render::render_frame(env, size).map_err(value_error)?;
    let side = (pixels.len() / 3).isqrt();
    let image = Array3::from_shape_vec((side, side, 3), pixels).map_err(value_error)?;
    Ok(image.into_pyarray(py))
}

/// One TurtleBot3 in one scenario (module docs).
#[pyclass(module = "turtlenav._turtlenav")]
struct Simulator {
    env: Env,
    seeds: EpisodeSeeds,
}

#[pymethods]
impl Simulator {
    /// `scenario`: a built-in name (static, dynamic, complex) or a scenario TOML path;
    /// `params_json`: sim-host `EnvParams` as JSON (missing fields take docs/SPEC.md's defaults).
    #[new]
    #[pyo3(signature = (scenario, params_json=None))]
    fn new(scenario: &str, params_json: Option<&str>) -> PyResult<Self> {
        let (scenario, params) = load(scenario, params_json)?;
        Ok(Self {
            env: Env::new(scenario, params),
            seeds: EpisodeSeeds::from_entropy(),
        })
    }

    /// Starts an episode: `(state, info)`.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        let obs = self.env.reset(self.seeds.next(seed));
        Ok((state_array(py, &obs), InfoRow::of_reset(&obs).to_dict(py)?))
    }

    /// The last scan as a `sensor_msgs/LaserScan` gives it, and the goal: a dict with `ranges`
    /// (float32: the sensor's beams, faults encoded as its driver does; the paper's 24 rays for
    /// the paper's sensor), `angle_min`, `angle_increment` (rad) and `goal` (x, y in the
    /// odometry frame, m): what `Policy.act_scan` takes, with the pose `info` gives
    /// (`odom_x`, `odom_y`, `odom_yaw`).
    fn scan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let obs = self.env.observation();
        let (beams, geometry) = if self.env.params().scan.is_paper_rays() {
            (
                obs.ranges.to_vec(),
                policy_core::ScanGeometry::full_turn(obs.ranges.len()),
            )
        } else {
            (self.env.beams().to_vec(), self.env.scan_geometry())
        };
        let d = PyDict::new(py);
        d.set_item("ranges", PyArray1::from_vec(py, beams))?;
        d.set_item("angle_min", geometry.angle_min)?;
        d.set_item("angle_increment", geometry.angle_increment)?;
        d.set_item("goal", obs.goal)?;
        Ok(d)
    }

    /// One control period: `(state, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: i64,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let s = self.env.step(action_index(action)?);
        Ok((
            state_array(py, &s.obs),
            s.reward.into(),
            s.terminated,
            s.truncated,
            InfoRow::of_step(&s).to_dict(py)?,
        ))
    }

    /// The world now as a `(size, size, 3)` uint8 RGB picture.
    #[pyo3(signature = (size=400))]
    fn render<'py>(&self, py: Python<'py>, size: u32) -> PyResult<Bound<'py, PyArray3<u8>>> {
        frame_array(py, &self.env, size)
    }

    /// The scenario's name.
    #[getter]
    fn scenario_name(&self) -> String {
        self.env.scenario().name().to_string()
    }

    /// The parameters in use, as JSON (every field, defaults included).
    #[getter]
    fn params_json(&self) -> PyResult<String> {
        serde_json::to_string(self.env.params()).map_err(value_error)
    }

    /// The largest goal distance the state can show (m), for the observation space.
    #[getter]
    fn goal_distance_bound(&self) -> f32 {
        goal_distance_bound(&self.env)
    }

    /// The seed of the run whose episodes `reset(None)` steps through.
    #[getter]
    fn run_seed(&self) -> u64 {
        self.seeds.run_seed
    }
}

/// N environments stepped together on Rust threads (module docs).
#[pyclass(module = "turtlenav._turtlenav")]
struct VectorSimulator {
    /// A `Mutex` makes the class `Sync` (its worker channels are not); Python's own borrow
    /// checks already serialise calls.
    envs: Mutex<VecEnv>,
    seeds: Vec<EpisodeSeeds>,
    /// Environments whose last step ended their episode: the next step resets them instead.
    autoreset: Vec<bool>,
}

type Batch<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyDict>,
);

#[pymethods]
impl VectorSimulator {
    /// `n` environments of `scenario` on up to `threads` threads (0: one per core, at most n).
    #[new]
    #[pyo3(signature = (scenario, n, params_json=None, threads=0))]
    fn new(scenario: &str, n: usize, params_json: Option<&str>, threads: usize) -> PyResult<Self> {
        if n == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let (scenario, params) = load(scenario, params_json)?;
        let threads = match threads {
            0 => std::thread::available_parallelism().map_or(1, |p| p.get()),
            t => t,
        };
        Ok(Self {
            envs: Mutex::new(VecEnv::new(scenario, params, n, threads)),
            seeds: vec![EpisodeSeeds::from_entropy(); n],
            autoreset: vec![false; n],
        })
    }

    /// Resets every environment; `seeds[i]` (or `None`) as a single environment's `reset`.
    #[pyo3(signature = (seeds=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<Vec<Option<u64>>>,
    ) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyDict>)> {
        let n = self.seeds.len();
        let seeds = seeds.unwrap_or_else(|| vec![None; n]);
        if seeds.len() != n {
            return Err(PyValueError::new_err(format!(
                "{} seeds for {n} environments",
                seeds.len()
            )));
        }
        let env_seeds: Vec<u64> = self
            .seeds
            .iter_mut()
            .zip(&seeds)
            .map(|(s, &seed)| s.next(seed))
            .collect();
        let envs = self.envs.get_mut().map_err(value_error)?;
        let obs = py.detach(|| envs.reset(&env_seeds));
        self.autoreset.fill(false);
        let rows: Vec<_> = obs
            .iter()
            .map(|o| (o, 0.0, false, false, InfoRow::of_reset(o)))
            .collect();
        let (states, .., info) = BatchArrays::new(py, n).into_batch(py, &rows)?;
        Ok((states, info))
    }

    /// Steps every environment (next-step autoreset: an environment whose episode ended on the
    /// previous call is reset instead, with reward 0 and both flags false, its action ignored).
    /// `actions`: an int64 array of shape `(n,)` (what `action_space.sample()` gives; read in
    /// place) or any sequence of `n` integers.
    fn step<'py>(&mut self, py: Python<'py>, actions: &Bound<'py, PyAny>) -> PyResult<Batch<'py>> {
        let n = self.seeds.len();
        let actions: Vec<i64> = match actions.extract::<PyReadonlyArray1<'py, i64>>() {
            Ok(a) => a.as_slice().map_err(value_error)?.to_vec(),
            Err(_) => actions.extract().map_err(|_| {
                PyValueError::new_err(format!(
                    "actions must be {n} integers (one per environment)"
                ))
            })?,
        };
        if actions.len() != n {
            return Err(PyValueError::new_err(format!(
                "{} actions for {n} environments",
                actions.len()
            )));
        }
        let mut indices = Vec::with_capacity(n);
        for (&a, &reset) in actions.iter().zip(&self.autoreset) {
            // An environment being reset ignores its action (Gymnasium's rule), even a bad one.
            indices.push(if reset { 0 } else { action_index(a)? });
        }
        let resets: Vec<(usize, u64)> = (0..n)
            .filter(|&i| self.autoreset[i])
            .map(|i| (i, self.seeds[i].next(None)))
            .collect();
        let envs = self.envs.get_mut().map_err(value_error)?;
        let pending = envs.start_step(&indices);
        // Allocated while the worker threads step (only the caller's chunk waits for this).
        let arrays = BatchArrays::new(py, n);
        let steps = py.detach(|| pending.finish());
        // Stepping an environment that is then reset changes nothing: a reset reseeds and
        // rebuilds all of its state.
        let reset_obs: Vec<(usize, Observation)> = if resets.is_empty() {
            Vec::new()
        } else {
            py.detach(|| {
                resets
                    .iter()
                    .map(|&(i, seed)| (i, envs.reset_one(i, seed)))
                    .collect()
            })
        };
        let mut rows: Vec<_> = steps
            .iter()
            .map(|s| {
                (
                    &s.obs,
                    f64::from(s.reward),
                    s.terminated,
                    s.truncated,
                    InfoRow::of_step(s),
                )
            })
            .collect();
        for (i, o) in &reset_obs {
            rows[*i] = (o, 0.0, false, false, InfoRow::of_reset(o));
        }
        for (flag, row) in self.autoreset.iter_mut().zip(&rows) {
            *flag = row.2 || row.3;
        }
        arrays.into_batch(py, &rows)
    }

    /// Environment `i` now as a `(size, size, 3)` uint8 RGB picture.
    #[pyo3(signature = (i, size=400))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        i: usize,
        size: u32,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        if i >= self.seeds.len() {
            return Err(PyValueError::new_err(format!("no environment {i}")));
        }
        let envs = self.envs.get_mut().map_err(value_error)?;
        envs.with_env(i, |e| frame_array(py, e, size))
    }

    /// The largest goal distance the state can show (m).
    #[getter]
    fn goal_distance_bound(&mut self) -> PyResult<f32> {
        let envs = self.envs.get_mut().map_err(value_error)?;
        Ok(envs.with_env(0, |e| goal_distance_bound(e)))
    }

    /// The parameters in use, as JSON.
    #[getter]
    fn params_json(&mut self) -> PyResult<String> {
        let envs = self.envs.get_mut().map_err(value_error)?;
        envs.with_env(0, |e| serde_json::to_string(e.params()))
            .map_err(value_error)
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.seeds.len()
    }

    /// Threads that step (the caller's included).
    #[getter]
    fn threads(&mut self) -> PyResult<usize> {
        Ok(self.envs.get_mut().map_err(value_error)?.threads())
    }
}

self_cell::self_cell!(
    /// A model file's bytes and the validated [`Model`] that borrows them.
    struct LoadedModel {
        owner: Vec<u8>,
        #[covariant]
        dependent: Model,
    }
);

/// An exported policy (`trainer-host export`), run by policy-core's integer code: the same
/// actions the robot's firmware computes.
#[pyclass(module = "turtlenav._turtlenav", frozen)]
struct Policy {
    model: LoadedModel,
    origin: String,
}

impl Policy {
    fn from_owned(bytes: Vec<u8>, origin: String) -> PyResult<Self> {
        let model = LoadedModel::try_new(bytes, |b| Model::from_bytes(b))
            .map_err(|e| PyValueError::new_err(format!("{origin}: not a usable model: {e}")))?;
        Ok(Self { model, origin })
    }

    fn model(&self) -> &Model<'_> {
        self.model.borrow_dependent()
    }

    /// The rows of `states` (`(n, N)` or one `(N,)` state, N the model's state length): a state
    /// of the other layout is refused, naming the one the model takes.
    fn rows(&self, states: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f32>>> {
        let layout = self.model().layout();
        let n = layout.state_len();
        let wrong = || {
            PyValueError::new_err(format!(
                "this model takes the {layout} state: states must have shape (n, {n}) or ({n},)"
            ))
        };
        if let Ok(a) = states.extract::<PyReadonlyArray2<'_, f32>>() {
            if a.shape()[1] != n {
                return Err(wrong());
            }
            let a = a.as_array();
            return Ok(a.rows().into_iter().map(|r| r.to_vec()).collect());
        }
        if let Ok(a) = states.extract::<PyReadonlyArray1<'_, f32>>() {
            if a.len() != n {
                return Err(wrong());
            }
            return Ok(vec![a.as_array().to_vec()]);
        }
        Err(PyValueError::new_err(format!(
            "states must be a float32 NumPy array of shape (n, {n}) or ({n},)"
        )))
    }
}

#[pymethods]
impl Policy {
    /// Reads and validates a model file; a bad file raises `ValueError` naming it and the fault.
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Self> {
        let bytes = std::fs::read(&path)
            .map_err(|e| PyOSError::new_err(format!("{}: {e}", path.display())))?;
        Self::from_owned(bytes, path.display().to_string())
    }

    /// A model from the bytes of a model file.
    #[staticmethod]
    fn from_bytes(bytes: Vec<u8>) -> PyResult<Self> {
        Self::from_owned(bytes, "model bytes".to_string())
    }

    /// Greedy actions (int64, `(n,)`) for raw states (float32, `(n, 28)` as the env returns them,
    /// or `(n, 36)`, `(n, 52)`, `(n, 56)` for a model on another layout: see `state_layout`).
    fn act<'py>(
        &self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let rows = self.rows(states)?;
        let model = *self.model();
        // `rows` checked every length: inference cannot fail.
        let actions: Vec<i64> = py.detach(|| {
            rows.iter()
                .map(|s| model.infer(s).map_or(-1, |i| i.action as i64))
                .collect()
        });
        Ok(PyArray1::from_vec(py, actions))
    }

    /// The greedy action for a raw LaserScan, as the ROS 2 node computes it: the beams (float32
    /// `ranges`, beam k at `angle_min + k * angle_increment`, rad, counter-clockwise from the
    /// heading; NaN, inf and 0 are no return) pooled into the 24 state ranges by policy-core's
    /// `pool_sectors` under the LDS-01 limits, the robot's `pose` (x, y, yaw in the odometry
    /// frame) and the `goal` (x, y, same frame) into the 28 values by `assemble_state`, and for a
    /// model on a state with motion `history` (a `StateHistory` of the model's layout, fed every
    /// scan in order) on top. Returns `(action, (v, omega), state)`: the twist is the action's,
    /// saturated to the Burger's wheels as the robot drives it; `state` the model's input.
    #[pyo3(signature = (ranges, angle_min, angle_increment, pose, goal, history = None))]
    #[allow(clippy::too_many_arguments, clippy::type_complexity)]
    fn act_scan<'py>(
        &self,
        py: Python<'py>,
        ranges: PyReadonlyArray1<'py, f32>,
        angle_min: f32,
        angle_increment: f32,
        pose: (f32, f32, f32),
        goal: (f32, f32),
        history: Option<PyRefMut<'py, StateHistory>>,
    ) -> PyResult<(i64, (f32, f32), Bound<'py, PyArray1<f32>>)> {
        let model = *self.model();
        let limits = policy_core::LidarLimits::LDS01;
        let beams = ranges.as_array();
        let beams = beams
            .as_slice()
            .ok_or_else(|| PyValueError::new_err("ranges must be a contiguous float32 array"))?;
        let geometry = policy_core::ScanGeometry {
            angle_min,
            angle_increment,
        };
        let pooled = policy_core::scan::pool_sectors(beams, geometry, &limits)
            .map_err(|e| PyValueError::new_err(format!("this scan cannot be pooled: {e}")))?;
        let pose = policy_core::Pose {
            x: pose.0,
            y: pose.1,
            yaw: pose.2,
        };
        let state = policy_core::state::assemble_state(&pooled, pose, goal, &limits);
        let layout = model.layout();
        let mut history = history;
        let input: Vec<f32> = match (layout, history.as_mut()) {
            (policy_core::StateLayout::Paper, _) => state.to_vec(),
            (_, Some(h)) if h.inner.layout() == layout => h.inner.push(&state, pose).to_vec(),
            (_, Some(h)) => {
                return Err(PyValueError::new_err(format!(
                    "this model takes the {layout} state; the history builds the {}",
                    h.inner.layout()
                )));
            }
            (_, None) => {
                return Err(PyValueError::new_err(format!(
                    "this model takes the {layout} state: pass history=StateHistory(\"{}\")",
                    layout.name()
                )));
            }
        };
        let inference = model.infer(&input).map_err(value_error)?;
        if let Some(h) = history.as_mut() {
            // The state with the last commands holds the one sent now (ignored by the others).
            h.inner.record_command(inference.action);
        }
        let robot = policy_core::RobotLimits::BURGER;
        let twist = robot.twist(robot.command(model.action_table(), inference.action));
        Ok((
            inference.action as i64,
            twist,
            PyArray1::from_vec(py, input),
        ))
    }

    /// Q values (float32, `(n, 5)`) for raw states, dequantised from the integer network.
    fn q_values<'py>(
        &self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let rows = self.rows(states)?;
        let model = *self.model();
        let q: Vec<f32> = py.detach(|| {
            rows.iter()
                .flat_map(|s| model.infer(s).map_or([f32::NAN; N_ACTIONS], |i| i.q))
                .collect()
        });
        let a = Array2::from_shape_vec((rows.len(), N_ACTIONS), q).map_err(value_error)?;
        Ok(a.into_pyarray(py))
    }

    /// Where the model came from (the exporter's provenance string).
    #[getter]
    fn provenance(&self) -> String {
        self.model().provenance().to_string()
    }

    /// `"dueling"` or `"plain"`.
    #[getter]
    fn head_kind(&self) -> &'static str {
        match self.model().head_kind() {
            policy_core::HeadKind::Dueling => "dueling",
            policy_core::HeadKind::Plain => "plain",
        }
    }

    /// The state the model takes: `"paper"` (28 values), `"history"` (36: with motion),
    /// `"motion"` (52: with others' motion) or `"motion-commands"` (56: and the last 4 actions).
    #[getter]
    fn state_layout(&self) -> &'static str {
        self.model().layout().name()
    }

    /// The integer kernel this CPU runs (`Portable`, `Avx2`, ...).
    #[getter]
    fn kernel(&self) -> String {
        format!("{:?}", self.model().kernel())
    }

    /// Seconds per control period the model was trained for.
    #[getter]
    fn control_period(&self) -> f32 {
        self.model().control_period()
    }

    fn __repr__(&self) -> String {
        format!("Policy({:?}, {})", self.origin, self.head_kind())
    }
}

/// Builds the state a model on a state with motion takes (policy-core's `StateHistory`, the
/// code the robot's controller runs) from the env's 28-value observations and the pose in `info`
/// (`x`, `y`, `yaw`). Call `reset()` at every episode's reset, as `trainer-host` does, and for
/// `"motion-commands"` `record_command(action)` after every action (`Policy.act_scan` does it).
#[pyclass(module = "turtlenav._turtlenav")]
struct StateHistory {
    inner: policy_core::StateHistory,
}

#[pymethods]
impl StateHistory {
    /// A history for states of `layout` (`"history"`, `"motion"`, or `"paper"`: the 28 values as
    /// they are).
    #[new]
    #[pyo3(signature = (layout = "history"))]
    fn new(layout: &str) -> PyResult<Self> {
        let layout = policy_core::StateLayout::from_name(layout).ok_or_else(|| {
            PyValueError::new_err(format!(
                "unknown state layout {layout:?} (\"paper\", \"history\", \"motion\" or \
                 \"motion-commands\")"
            ))
        })?;
        Ok(Self {
            inner: policy_core::StateHistory::new(layout),
        })
    }

    /// Forgets the previous observations: the next state's motion values are 0, its commands
    /// straight ahead.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// Records the action sent on the last state (0-4), which `"motion-commands"` states hold;
    /// call after every action, in order.
    fn record_command(&mut self, action: usize) {
        self.inner.record_command(action);
    }

    /// The state (float32, `(36,)` for `"history"`, `(52,)` for `"motion"`, `(56,)` for
    /// `"motion-commands"`) for observation `obs`
    /// (float32, `(28,)`)
    /// seen at pose `(x, y, yaw)`; feed every observation, in order.
    fn push<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyReadonlyArray1<'py, f32>,
        x: f32,
        y: f32,
        yaw: f32,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let obs = obs.as_array();
        let state: [f32; STATE_LEN] =
            obs.as_slice()
                .and_then(|s| s.try_into().ok())
                .ok_or_else(|| {
                    PyValueError::new_err(format!("obs must be a contiguous ({STATE_LEN},) array"))
                })?;
        let pose = policy_core::Pose { x, y, yaw };
        Ok(PyArray1::from_slice(py, self.inner.push(&state, pose)))
    }

    /// `"paper"`, `"history"`, `"motion"` or `"motion-commands"`.
    #[getter]
    fn layout(&self) -> &'static str {
        self.inner.layout().name()
    }
}

/// Names of the built-in scenarios.
#[pyfunction]
fn builtin_scenarios() -> Vec<&'static str> {
    sim_host::scenario::BUILTIN
        .iter()
        .map(|(name, _)| *name)
        .collect()
}

/// The trainer's input normalisation `(scale, offset)`, float32 `(28,)` each (policy-core's
/// `Normalisation::default_for_lds01`: every value into [0, 1], the bearing into (-1, 1]).
#[pyfunction]
fn trainer_normalisation(py: Python<'_>) -> (Bound<'_, PyArray1<f32>>, Bound<'_, PyArray1<f32>>) {
    let n = policy_core::Normalisation::<STATE_LEN>::default_for_lds01();
    (
        PyArray1::from_slice(py, &n.scale),
        PyArray1::from_slice(py, &n.offset),
    )
}

#[pymodule]
fn _turtlenav(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Simulator>()?;
    m.add_class::<VectorSimulator>()?;
    m.add_class::<Policy>()?;
    m.add_class::<StateHistory>()?;
    m.add_function(wrap_pyfunction!(builtin_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(trainer_normalisation, m)?)?;
    m.add("STATE_LEN", STATE_LEN)?;
    m.add("N_ACTIONS", N_ACTIONS)?;
    Ok(())
}
