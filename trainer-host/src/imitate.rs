//! A learner taught by the oracle: DAgger (Ross, Gordon and Bagnell 2011) with a scripted
//! teacher that reads the world's true state (`sim_host::baseline`), into a run folder that
//! `export`, `eval` and `train --resume` (PER-D2MQN fine-tuning from the taught network) take as
//! they take any run.
//!
//! Round 0: the teacher drives `round_episodes` training episodes (`episode_seed(seed, k)`, the
//! episodes `train` would play) and every state the student sees is kept with the teacher's
//! action. Each later round the student drives (its greedy action on the network so far) and the
//! teacher labels the states the student visits: the mistakes the student makes are where the
//! data grows. After each round the network is trained for `epochs` passes over everything
//! gathered with DQfD's large-margin loss ([`crate::learner::Learner::imitation_step`]), where the
//! oracle's right answers are every first move whose best plan is within 2 periods of its best
//! (`sim_host::baseline::Scripted::good_actions`): where several moves are as good, the label of
//! one would be noise. The run
//! folder holds the config (its `episodes` are the fine-tuning's), the checkpoint at episode 0
//! (online = target = the taught network, Adam fresh, the replay empty) and `imitation.csv`, a
//! row per round ([`RoundRecord`]).
//!
//! The options measured in `docs/results/taught/`: the episodes may take several worlds and
//! LIDARs in turn ([`ImitateOptions::worlds`], [`ImitateOptions::scans`]; one teacher per world);
//! the states where one of the oracle's moves is doomed may weigh more
//! ([`ImitateOptions::critical_weight`]) and the teacher may take over a doomed move
//! ([`ImitateOptions::rescue`]); the right answers may be narrowed to those the state itself shows
//! clear ([`ImitateOptions::berth`]); in some worlds a learned policy may be the teacher instead
//! of the oracle ([`ImitateOptions::learned_teacher`]): among random walkers a student copies a
//! teacher whose moves rest on its own state (docs/results/taught/ section 2), and the oracle's
//! do not.

use std::path::PathBuf;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use sim_host::baseline::{ALL_RAYS, Controller, Scripted, clear_actions, rays_on_unforeseeable};
use sim_host::rollout::{Command, RolloutStats, episode_seed, run_episode_seeing_world};

use crate::checkpoint::{RowsToSave, SEGMENT_ROWS};
use crate::config::TrainConfig;
use crate::demonstrations::{DEMO_GOOD_FILE, DEMO_STATES_FILE, encode_states};
use crate::input::NetInput;
use crate::learner::Learner;
use crate::run::{OpenMode, RunDir, RunError};
use crate::train::{TrainError, checkpoint_of, make_env};

/// File of the rounds' records, in the run folder.
pub const IMITATION_FILE: &str = "imitation.csv";

/// An imitation that could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImitateError {
    /// The options are out of range.
    #[error("imitate: {0}")]
    Options(String),
    /// The world could not be made.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// The run folder could not be made or written.
    #[error(transparent)]
    Run(#[from] RunError),
    /// A file of the run folder (the rounds, the demonstrations) could not be written.
    #[error("{path}: {reason}")]
    Write {
        /// The file.
        path: String,
        /// What failed.
        reason: String,
    },
}

/// How to teach.
#[derive(Clone, Debug)]
pub struct ImitateOptions {
    /// The run folder to create.
    pub out: PathBuf,
    /// The teacher: a controller that answers with actions (the oracle; or the reactive one).
    pub teacher: Controller,
    /// Rounds of DAgger (round 0: the teacher drives).
    pub rounds: u32,
    /// Episodes per round.
    pub round_episodes: u32,
    /// Passes over the gathered states after each round.
    pub epochs: u32,
    /// The large-margin loss's margin (DQfD's 0.8).
    pub margin: f32,
    /// Times each pass takes a state where one of the moves is doomed (the oracle's
    /// `Scripted::doomed_actions`: no plan starting with it stays clear for the horizon), so
    /// that the rare states where a wrong move collides weigh more; 1: as often as any other.
    pub critical_weight: u32,
    /// Where the student's move is one of the oracle's doomed ones, the teacher's is taken
    /// instead (the state labelled as any other): the episode goes on past a mistake that would
    /// end it, so later rounds gather the states after it too (HG-DAgger's expert takeover,
    /// Kelly et al. 2019, on the teacher's own judgement).
    pub rescue: bool,
    /// Right answers narrowed to the moves the state itself shows clear: of the oracle's, those
    /// whose 1 s arc keeps this much beyond the collision distance from the scan points of
    /// [`ImitateOptions::berth_around`] (`sim_host::baseline::clear_actions`, the reactive
    /// controller's test); where none of them does, every move that does; where no move does,
    /// the oracle's; 0: off. The oracle's safety near a mover rests on what the scan does not
    /// carry, and a student copying it without that knowledge collides (docs/results/taught/).
    pub berth: f32,
    /// Which scan points the berth is kept from.
    pub berth_around: BerthAround,
    /// The worlds the episodes are played in, in turn (episode k in `worlds[k % len]`); empty:
    /// the config's scenario alone. The run's config keeps its scenario (what `export`
    /// calibrates on and `train --resume` fine-tunes in).
    pub worlds: Vec<String>,
    /// The LIDARs the episodes are seen with, in turn within each world (episode k in pair
    /// `k % (worlds x scans)` of the worlds' and scans' product, world-major); empty: the
    /// config's. A student taught with one sensor's returns alone drives another's worse.
    pub scans: Vec<sim_host::ScanModel>,
    /// A learned policy that labels the states of some worlds in the oracle's place.
    pub learned_teacher: Option<LearnedTeacher>,
    /// Print a line per round on stderr.
    pub progress: bool,
}

/// A learned policy as the teacher of some worlds: an exported int8 model (any state layout: it
/// builds its own state from the same observations and the commands sent). There its greedy
/// action is the one right answer and the driver of round 0; the oracle still judges which moves
/// are doomed (the critical weight, the rescue, whose move is the oracle's).
#[derive(Clone, Debug)]
pub struct LearnedTeacher {
    /// The model file (`trainer-host export`'s postcard).
    pub model: PathBuf,
    /// The worlds it teaches in, each one of [`ImitateOptions::worlds`].
    pub worlds: Vec<String>,
    /// Right answers are the actions whose Q is within this share of the best one's (of
    /// `max(|Q_best|, 1)`, the clear-preference rule of the int8 agreement target, docs/SPEC.md
    /// section 20); 0: the greedy action alone. Where the teacher hardly prefers one move, the
    /// label of one would be noise (as for the oracle's as-good moves).
    pub gap: f32,
}

/// The learned teacher at work: its model, the state it builds for it, and where it teaches.
struct LearnedLabeller<'a> {
    model: policy_core::Model<'a>,
    input: NetInput,
    /// For each training environment, whether it teaches there.
    here: Vec<bool>,
    gap: f32,
}

impl<'a> LearnedLabeller<'a> {
    /// The teacher of `learned` from its model file's `bytes`, for the `envs` training
    /// environments of `options`; a file that is no model is refused by name.
    fn new(
        bytes: &'a [u8],
        learned: &LearnedTeacher,
        options: &ImitateOptions,
        envs: usize,
    ) -> Result<Self, ImitateError> {
        let model = policy_core::Model::from_bytes(bytes)
            .map_err(|e| learned_teacher_error(learned, &e.to_string()))?;
        Ok(Self {
            input: NetInput::new(model.layout()),
            model,
            here: learned_worlds(learned, options, envs),
            gap: learned.gap,
        })
    }

    /// Itself with its state started over where it teaches in environment `world`'s episode.
    fn start(&mut self, world: usize) -> Option<&mut Self> {
        self.here[world].then(|| {
            self.input.reset();
            self
        })
    }

    /// Its greedy action on `obs` and the right answers (the moves near its best).
    fn label(&mut self, obs: &sim_host::Observation) -> Result<(usize, u8), String> {
        let inference = self
            .model
            .infer(self.input.raw(obs))
            .map_err(|e| format!("the learned teacher: {e}"))?;
        Ok((inference.action, near_best(&inference.q, self.gap)))
    }
}

/// The actions whose Q is within `gap x max(|Q_best|, 1)` of the best (the best always).
fn near_best(q: &[f32; policy_core::N_ACTIONS], gap: f32) -> u8 {
    let best = q.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let within = gap * best.abs().max(1.0);
    q.iter()
        .enumerate()
        .filter(|&(_, &v)| best - v <= within)
        .fold(0u8, |bits, (a, _)| bits | 1 << a)
}

/// The scan points a teacher's berth ([`ImitateOptions::berth`]) is kept from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BerthAround {
    /// The returns on movers that neither follow a known path nor give way (random walkers,
    /// blind pedestrians: `sim_host::baseline::rays_on_unforeseeable`, read from the world).
    Movers,
    /// Every return, walls too.
    Everything,
    /// Every return, walls too, while the state shows an unforeseeable mover (some ray of
    /// `Movers` has one); none otherwise: among walkers the berth of `Everything`, elsewhere the
    /// oracle's own passing of walls.
    EverythingNearMovers,
}

/// One round, as `imitation.csv` holds it.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoundRecord {
    /// Round (0: the teacher drove).
    pub round: u32,
    /// Who drove: `teacher` or `student`.
    pub driver: String,
    /// Episodes of the round.
    pub episodes: u32,
    /// States gathered so far (all rounds).
    pub states: usize,
    /// Share of this round's states where the student's greedy action (before this round's
    /// training) was one of the teacher's right answers (the oracle's: its first moves within 2
    /// periods of its best plan's).
    #[serde(serialize_with = "crate::csvio::fixed::<4, _>")]
    pub agreement: f64,
    /// Collision-free share of the round's episodes (the driver's).
    #[serde(serialize_with = "crate::csvio::fixed::<4, _>")]
    pub success_rate: f64,
    /// Goals per episode of the round's episodes.
    #[serde(serialize_with = "crate::csvio::fixed::<4, _>")]
    pub goals_per_episode: f64,
    /// Share of the round's periods where the teacher's move replaced the student's doomed one
    /// ([`ImitateOptions::rescue`]; 0 without it).
    #[serde(serialize_with = "crate::csvio::fixed::<4, _>")]
    pub rescued: f64,
    /// Mean loss of the last training pass.
    #[serde(serialize_with = "crate::csvio::fixed::<6, _>")]
    pub loss: f64,
}

/// A round's counts of the periods gathered.
#[derive(Default)]
struct Tally {
    /// Where the student's greedy action was a right answer.
    agree: usize,
    /// All of them.
    seen: usize,
    /// Where the teacher's move replaced the student's doomed one.
    rescued: usize,
}

impl RoundRecord {
    fn of(
        round: u32,
        options: &ImitateOptions,
        states: usize,
        tally: Tally,
        stats: &RolloutStats,
        loss: f64,
    ) -> Self {
        let share = |count: usize| count as f64 / tally.seen.max(1) as f64;
        Self {
            round,
            driver: if round > 0 { "student" } else { "teacher" }.into(),
            episodes: options.round_episodes,
            states,
            agreement: share(tally.agree),
            rescued: share(tally.rescued),
            success_rate: stats.success_rate(),
            goals_per_episode: stats.goals_per_episode(),
            loss,
        }
    }
}

/// Teaches a network for `config` (its scenario, sensor, state layout, seed, batch size and
/// Adam) and writes the run folder (module docs). Returns the rounds.
pub fn imitate(
    config: &TrainConfig,
    options: &ImitateOptions,
) -> Result<Vec<RoundRecord>, ImitateError> {
    check_options(options)?;
    tch::set_num_threads(config.threads as i32);
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut learner = Learner::new(config, &mut rng);
    let mut envs = training_worlds(config, &options.worlds, &options.scans)?;
    // One teacher per world: the oracle maps a fixed world once, at its first episode.
    let mut teachers: Vec<Scripted> = envs
        .iter()
        .map(|env| Scripted::new(options.teacher, env.params()))
        .collect();
    let learned_bytes = read_learned_teacher(options)?;
    let mut labeller = (learned_bytes.as_ref())
        .map(|(learned, bytes)| LearnedLabeller::new(bytes, learned, options, envs.len()))
        .transpose()?;
    let mut input = NetInput::new(config.state);
    let n = config.state.state_len();
    let (mut states, mut labels) = (Vec::<f32>::new(), Vec::<u8>::new());
    let mut critical = Vec::<bool>::new();
    let mut records = Vec::new();
    for round in 0..options.rounds {
        let student_drives = round > 0;
        let mut tally = Tally::default();
        let mut stats = RolloutStats::default();
        for k in 0..options.round_episodes {
            let episode = round * options.round_episodes + k;
            let seed = episode_seed(config.seed, episode);
            input.reset();
            let world = episode as usize % envs.len();
            let (env, teacher) = (&mut envs[world], &mut teachers[world]);
            let mut learned = labeller.as_mut().and_then(|l| l.start(world));
            let mut started = false;
            let controller = |env: &sim_host::Env, obs: &sim_host::Observation| {
                if !started {
                    teacher.start(env, seed);
                    started = true;
                }
                let x = input.next(obs);
                let Command::Action(oracle) = teacher.command(env, obs) else {
                    return Err("the teacher must answer with actions".to_string());
                };
                let (label, good) = match learned.as_deref_mut() {
                    Some(learned) => learned.label(obs)?,
                    None => (oracle, right_answers(teacher, oracle, env, obs, options)),
                };
                let own = learner.online.greedy(&x);
                tally.agree += usize::from(good & (1 << own) != 0);
                tally.seen += 1;
                let doomed = teacher.doomed_actions().unwrap_or(0);
                states.extend_from_slice(&x);
                labels.push(good);
                critical.push(doomed != 0);
                let rescue = options.rescue && doomed & (1 << own) != 0;
                tally.rescued += usize::from(student_drives && rescue);
                let sent = match (student_drives, rescue) {
                    (true, false) => own,
                    (true, true) => oracle,
                    (false, _) => label,
                };
                input.record_command(sent);
                if let Some(learned) = learned.as_deref_mut() {
                    learned.input.record_command(sent);
                }
                Ok(Command::Action(sent))
            };
            let e = run_episode_seeing_world(env, episode, seed, controller, |_| Ok(()))
                .map_err(ImitateError::Options)?;
            stats.add(&e);
        }
        let loss = train_epochs(
            &mut learner,
            config.batch_size,
            (&states, &labels, &critical),
            n,
            options,
            &mut rng,
        );
        let record = RoundRecord::of(round, options, labels.len(), tally, &stats, loss);
        if options.progress {
            print_round(&record);
        }
        records.push(record);
    }
    learner.sync_target();
    write_run(
        config,
        options,
        &learner,
        &rng,
        &records,
        (&states, &labels),
    )?;
    Ok(records)
}

/// The right answers for the teacher's last command (`label`, its action): the oracle's as-good
/// first moves, else its one action; with a berth, those of them the state shows clear, else
/// every move it shows clear, else the oracle's.
fn right_answers(
    teacher: &Scripted,
    label: usize,
    env: &sim_host::Env,
    obs: &sim_host::Observation,
    options: &ImitateOptions,
) -> u8 {
    let good = teacher.good_actions().unwrap_or(1 << label);
    if options.berth <= 0.0 {
        return good;
    }
    let rays = match options.berth_around {
        BerthAround::Movers => rays_on_unforeseeable(env, obs),
        BerthAround::Everything => ALL_RAYS,
        BerthAround::EverythingNearMovers => {
            if rays_on_unforeseeable(env, obs) == 0 {
                return good;
            }
            ALL_RAYS
        }
    };
    let clear = clear_actions(env.params(), obs, options.berth, rays);
    if good & clear != 0 {
        good & clear
    } else if clear != 0 {
        clear
    } else {
        good
    }
}

/// One environment per training world and LIDAR (the config's scenario and scan where the lists
/// are empty), world-major, each with the config's drive.
fn training_worlds(
    config: &TrainConfig,
    worlds: &[String],
    scans: &[sim_host::ScanModel],
) -> Result<Vec<sim_host::Env>, ImitateError> {
    let worlds = if worlds.is_empty() {
        std::slice::from_ref(&config.scenario)
    } else {
        worlds
    };
    let scans = if scans.is_empty() {
        std::slice::from_ref(&config.scan)
    } else {
        scans
    };
    let mut envs = Vec::with_capacity(worlds.len() * scans.len());
    for world in worlds {
        for &scan in scans {
            let config = TrainConfig {
                scenario: world.clone(),
                scan,
                ..config.clone()
            };
            envs.push(make_env(&config)?);
        }
    }
    Ok(envs)
}

/// The learned teacher, if any, with its model file's bytes.
fn read_learned_teacher(
    options: &ImitateOptions,
) -> Result<Option<(&LearnedTeacher, Vec<u8>)>, ImitateError> {
    let Some(learned) = &options.learned_teacher else {
        return Ok(None);
    };
    let bytes = std::fs::read(&learned.model)
        .map_err(|e| learned_teacher_error(learned, &e.to_string()))?;
    Ok(Some((learned, bytes)))
}

/// What is wrong with the learned teacher's model file, named.
fn learned_teacher_error(learned: &LearnedTeacher, reason: &str) -> ImitateError {
    ImitateError::Options(format!(
        "--learned-teacher {}: {reason}",
        learned.model.display()
    ))
}

/// For each training environment (world-major, as [`training_worlds`] makes them), whether the
/// learned teacher teaches there.
fn learned_worlds(learned: &LearnedTeacher, options: &ImitateOptions, envs: usize) -> Vec<bool> {
    let scans = options.scans.len().max(1);
    (0..envs)
        .map(|i| {
            options
                .worlds
                .get(i / scans)
                .is_some_and(|world| learned.worlds.contains(world))
        })
        .collect()
}

/// Refuses no rounds, no episodes, no epochs, a margin that is not positive and a learned
/// teacher without worlds or in a world not taught.
fn check_options(options: &ImitateOptions) -> Result<(), ImitateError> {
    if options.rounds == 0
        || options.round_episodes == 0
        || options.epochs == 0
        || options.critical_weight == 0
    {
        return Err(ImitateError::Options(
            "--rounds, --round-episodes, --epochs and --critical-weight must be at least 1".into(),
        ));
    }
    if let Some(learned) = &options.learned_teacher {
        if let Some(stray) = learned
            .worlds
            .iter()
            .find(|world| !options.worlds.contains(world))
        {
            return Err(ImitateError::Options(format!(
                "--learned-teacher-worlds: {stray} is not one of --worlds ({})",
                options.worlds.join(",")
            )));
        }
        if !(learned.gap.is_finite() && learned.gap >= 0.0) {
            return Err(ImitateError::Options(format!(
                "--learned-teacher-gap must be >= 0, got {}",
                learned.gap
            )));
        }
        if learned.worlds.is_empty() {
            return Err(ImitateError::Options(
                "--learned-teacher needs --learned-teacher-worlds (the worlds it teaches in)"
                    .into(),
            ));
        }
    }
    if !(options.margin.is_finite() && options.margin > 0.0) {
        return Err(ImitateError::Options(format!(
            "--margin must be > 0, got {}",
            options.margin
        )));
    }
    Ok(())
}

/// The round's progress line, on stderr.
fn print_round(record: &RoundRecord) {
    eprintln!(
        "imitate: round {} ({}) {} states, agreement {:.1}%, collision-free {:.0}%, \
         goals/episode {:.2}, loss {:.4}",
        record.round,
        record.driver,
        record.states,
        100.0 * record.agreement,
        100.0 * record.success_rate,
        record.goals_per_episode,
        record.loss
    );
}

/// `epochs` shuffled passes of batches over the gathered states (a critical one
/// `critical_weight` times each); the last pass's mean loss.
fn train_epochs(
    learner: &mut Learner,
    learner_batch: usize,
    (states, labels, critical): (&[f32], &[u8], &[bool]),
    n: usize,
    options: &ImitateOptions,
    rng: &mut ChaCha8Rng,
) -> f64 {
    let batch = learner_batch.min(labels.len()).max(1);
    let repeats = |i: usize| {
        if critical[i] {
            options.critical_weight
        } else {
            1
        }
    };
    let mut order: Vec<usize> = (0..labels.len())
        .flat_map(|i| std::iter::repeat_n(i, repeats(i) as usize))
        .collect();
    let (mut x, mut y) = (Vec::with_capacity(batch * n), Vec::with_capacity(batch));
    let mut last = 0.0;
    for _ in 0..options.epochs {
        order.shuffle(rng);
        let (mut sum, mut batches) = (0.0, 0u32);
        for chunk in order.chunks(batch) {
            x.clear();
            y.clear();
            for &i in chunk {
                x.extend_from_slice(&states[i * n..(i + 1) * n]);
                y.push(labels[i]);
            }
            sum += learner.imitation_step(&x, &y, options.margin);
            batches += 1;
        }
        last = sum / f64::from(batches.max(1));
    }
    last
}

/// The run folder: config, the rounds, the demonstrations, then the checkpoint at episode 0
/// (last: its presence says a run is here, so a kill before it leaves nothing to resume).
fn write_run(
    config: &TrainConfig,
    options: &ImitateOptions,
    learner: &Learner,
    rng: &ChaCha8Rng,
    records: &[RoundRecord],
    (states, good): (&[f32], &[u8]),
) -> Result<(), ImitateError> {
    let (run, _) = RunDir::open(&options.out, config, OpenMode::Create)?;
    let write = |name: &str, bytes: &[u8]| {
        let path = options.out.join(name);
        crate::checkpoint::write_atomically(&path, bytes).map_err(|e| ImitateError::Write {
            path: path.display().to_string(),
            reason: e.to_string(),
        })
    };
    write(IMITATION_FILE, &crate::csvio::file(records))?;
    write(DEMO_STATES_FILE, &encode_states(states))?;
    write(DEMO_GOOD_FILE, good)?;
    let (state, tensors) = checkpoint_of(config, learner, rng, 0, 0, 0.0);
    let nothing_written = |_| false;
    let rows = RowsToSave {
        rows: learner.replay.rows(),
        row_len: learner.replay.row_layout().len(),
        segment_rows: SEGMENT_ROWS,
        written: &nothing_written,
    };
    run.save_checkpoint(&state, &tensors, &rows, &[])?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::near_best;

    #[test]
    fn the_learned_teachers_right_answers_are_the_moves_near_its_best() {
        let q = [100.0, 99.5, 90.0, 98.9, -5.0];
        assert_eq!(near_best(&q, 0.0), 0b00001);
        // 1% of |Q_best| = 1: the moves within 1 of 100.
        assert_eq!(near_best(&q, 0.01), 0b00011);
        assert_eq!(near_best(&q, 0.02), 0b01011);
        // Below 1 in size the share is of 1; a negative best is measured by its size.
        assert_eq!(near_best(&[0.2, 0.195, 0.1, 0.0, 0.191], 0.01), 0b10011);
        assert_eq!(
            near_best(&[-50.0, -50.4, -51.0, -60.0, -50.6], 0.01),
            0b00011
        );
    }
}
