//! Experience replay: uniform (DQN, Duel DQN) and proportional prioritized (PMR-DQN, PER-D2MQN;
//! Schaul et al. 2016, Sec. 3.3, as in OpenAI baselines' `PrioritizedReplayBuffer`).
//!
//! Transitions live in one preallocated `capacity x row` array (a ring), one row per transition:
//! `s (N) | s' (N) | a | r | discount` ([`RowLayout`]; N = 28, 36, 52 or 56, the state layout's),
//! where `discount = gamma * (1 - terminal)` (a collision is terminal; the 500-step time limit is
//! not, so it bootstraps). Priorities live in a [`SumTree`] (sum and min over `p^alpha`), so
//! drawing, weighting and updating a batch costs O(B log N).
//!
//! Why host memory and not a preallocated tensor gathered with `index_select`: libtorch runs on
//! the CPU here, so a tensor's storage is host memory anyway, and every libtorch call costs
//! 1-4 us of dispatch and allocation at these sizes (docs/PERFORMANCE.md). Storing a row into a
//! tensor took four calls per environment step and a gather two; here a store is a `memcpy` and
//! a batch is gathered on the host into [`Batch`], whose states become one tensor with one
//! `from_slice` in [`crate::learner::Learner::update`].

use rand::RngExt;

/// Where each field of a stored transition lies in its row, for states of `state_len` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RowLayout {
    /// Values per state.
    pub state_len: usize,
}

impl RowLayout {
    /// Floats per stored transition.
    #[allow(clippy::len_without_is_empty)] // a row is never empty
    pub const fn len(self) -> usize {
        2 * self.state_len + 3
    }
    /// Column of the action (stored as an exact small float).
    pub const fn action(self) -> usize {
        2 * self.state_len
    }
    /// Column of the reward.
    pub const fn reward(self) -> usize {
        2 * self.state_len + 1
    }
    /// Column of `gamma * (1 - terminal)`.
    pub const fn discount(self) -> usize {
        2 * self.state_len + 2
    }
}

/// A binary tree over `capacity` leaves keeping, at every inner node, the sum and the minimum of
/// its leaves. Sampling by prefix sum and updating a leaf are O(log N).
#[derive(Clone, Debug)]
pub struct SumTree {
    leaves: usize,
    sum: Vec<f64>,
    min: Vec<f64>,
}

impl SumTree {
    /// A tree with room for `capacity` leaves, all zero.
    pub fn new(capacity: usize) -> Self {
        let leaves = capacity.max(1).next_power_of_two();
        Self {
            leaves,
            sum: vec![0.0; 2 * leaves],
            min: vec![f64::INFINITY; 2 * leaves],
        }
    }

    /// Sets leaf `i` to `value` (>= 0) and repairs the path to the root.
    pub fn set(&mut self, i: usize, value: f64) {
        let mut node = i + self.leaves;
        self.sum[node] = value;
        self.min[node] = value;
        while node > 1 {
            node /= 2;
            self.sum[node] = self.sum[2 * node] + self.sum[2 * node + 1];
            self.min[node] = self.min[2 * node].min(self.min[2 * node + 1]);
        }
    }

    /// [`SumTree::set`] of `values[k]` at leaf `leaves[k]` for every k in order (a leaf named twice
    /// keeps its last value), with the paths to the root repaired a level at a time: every inner
    /// node is recomputed after the last change below it, from the same children, so the tree is
    /// the one the sets in turn leave. `nodes` is scratch space.
    pub fn set_many(
        &mut self,
        leaves: &[usize],
        values: impl Iterator<Item = f64>,
        nodes: &mut Vec<usize>,
    ) {
        nodes.clear();
        for (&i, value) in leaves.iter().zip(values) {
            let node = i + self.leaves;
            self.sum[node] = value;
            self.min[node] = value;
            nodes.push(node);
        }
        let mut level_nodes = self.leaves;
        while level_nodes > 1 {
            for node in nodes.iter_mut() {
                *node /= 2;
                let n = *node;
                self.sum[n] = self.sum[2 * n] + self.sum[2 * n + 1];
                self.min[n] = self.min[2 * n].min(self.min[2 * n + 1]);
            }
            level_nodes /= 2;
        }
    }

    /// The value of leaf `i`.
    pub fn get(&self, i: usize) -> f64 {
        self.sum[i + self.leaves]
    }

    /// Sum of all leaves.
    pub fn total(&self) -> f64 {
        self.sum[1]
    }

    /// Smallest leaf that was ever set (infinity when none was).
    pub fn min(&self) -> f64 {
        self.min[1]
    }

    /// The leaf `i` such that the leaves before it sum to at most `mass` and the leaves up to
    /// and including it sum to more (for `0 <= mass < total`).
    pub fn find_prefix(&self, mut mass: f64) -> usize {
        let mut node = 1;
        while node < self.leaves {
            let left = 2 * node;
            if self.sum[left] > mass {
                node = left;
            } else {
                mass -= self.sum[left];
                node = left + 1;
            }
        }
        node - self.leaves
    }

    /// [`SumTree::find_prefix`] of every mass of `masses`, into `out` (cleared first), in their
    /// order. The descents go down the tree side by side, a level at a time, so the memory reads
    /// of one level (a cache miss each in a tree of a million leaves) are independent and overlap;
    /// each descent makes the same comparisons and subtractions as `find_prefix`, so the leaves
    /// are the same.
    pub fn find_prefixes(&self, masses: &mut [f64], out: &mut Vec<usize>) {
        out.clear();
        out.resize(masses.len(), 1);
        // Every leaf is at the same depth: one pass per level moves every descent one down.
        let mut level_nodes = 1;
        while level_nodes < self.leaves {
            for (node, mass) in out.iter_mut().zip(masses.iter_mut()) {
                let left = 2 * *node;
                let left_sum = self.sum[left];
                if left_sum > *mass {
                    *node = left;
                } else {
                    *mass -= left_sum;
                    *node = left + 1;
                }
            }
            level_nodes *= 2;
        }
        out.iter_mut().for_each(|node| *node -= self.leaves);
    }
}

/// Settings of prioritized replay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerParams {
    /// Priority exponent alpha.
    pub alpha: f64,
    /// Added to |delta| so no transition gets priority zero.
    pub eps: f64,
}

/// One sampled batch, gathered on the host.
#[derive(Clone, Debug, Default)]
pub struct Batch {
    /// Buffer slots of the rows, for [`Replay::update_priorities`].
    pub slots: Vec<usize>,
    /// `2B x 28`: the B states `s`, then the B next states `s'`.
    pub states: Vec<f32>,
    /// Actions taken.
    pub actions: Vec<usize>,
    /// Rewards.
    pub rewards: Vec<f32>,
    /// `gamma (1 - terminal)`.
    pub discounts: Vec<f32>,
    /// Importance weights (all 1 under uniform replay).
    pub weights: Vec<f32>,
    /// The prefix masses drawn under PER (scratch space of [`Replay::sample_into`]).
    pub masses: Vec<f64>,
}

/// The replay buffer; prioritized when built with [`PerParams`].
pub struct Replay {
    row: RowLayout,
    data: Vec<f32>,
    capacity: usize,
    len: usize,
    next: usize,
    per: Option<(PerParams, SumTree)>,
    max_priority: f64,
    /// Transitions stored since the buffer was made or restored (not saved: what a checkpoint
    /// needs to know of it is [`Replay::written_since`]).
    pushed: u64,
    /// Scratch space of [`Replay::update_priorities`].
    scratch_nodes: Vec<usize>,
}

/// Where the buffer's writing stood at one moment ([`Replay::mark`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReplayMark {
    next: usize,
    pushed: u64,
}

/// What a checkpoint keeps of a buffer.
pub struct ReplayState {
    /// The filled rows, `len * RowLayout::len` floats, in slot order.
    pub rows: Vec<f32>,
    /// Next slot to write.
    pub next: usize,
    /// `p^alpha` of every filled slot (empty for uniform replay).
    pub priorities: Vec<f64>,
    /// Largest priority seen so far (new transitions get it).
    pub max_priority: f64,
}

impl Replay {
    /// An empty buffer of `capacity` transitions of states of `state_len` values (zeroed pages
    /// are only touched when used).
    pub fn new(capacity: usize, state_len: usize, per: Option<PerParams>) -> Self {
        let row = RowLayout { state_len };
        Self {
            row,
            data: vec![0.0; capacity * row.len()],
            capacity,
            len: 0,
            next: 0,
            per: per.map(|p| (p, SumTree::new(capacity))),
            max_priority: 1.0,
            pushed: 0,
            scratch_nodes: Vec::new(),
        }
    }

    /// Where the writing stands now.
    pub fn mark(&self) -> ReplayMark {
        ReplayMark {
            next: self.next,
            pushed: self.pushed,
        }
    }

    /// Whether any slot of `slots` was written since `mark`: the ring's slots from the mark's
    /// `next` on, one per transition stored since.
    pub fn written_since(&self, mark: ReplayMark, slots: std::ops::Range<usize>) -> bool {
        let n = self.pushed - mark.pushed;
        if n == 0 || slots.is_empty() {
            return false;
        }
        if n >= self.capacity as u64 {
            return true;
        }
        let (start, end) = (mark.next, mark.next + n as usize);
        let overlaps = |a: usize, b: usize| a < slots.end && slots.start < b;
        overlaps(start, end.min(self.capacity))
            || (end > self.capacity && overlaps(0, end - self.capacity))
    }

    /// The filled rows, `len * RowLayout::len` floats, slot order (what a checkpoint saves).
    pub fn rows(&self) -> &[f32] {
        &self.data[..self.len * self.row.len()]
    }

    /// A copy of everything a checkpoint keeps but the rows ([`Replay::rows`]): `rows` is empty.
    pub fn state_without_rows(&self) -> ReplayState {
        let priorities = match &self.per {
            Some((_, tree)) => (0..self.len).map(|i| tree.get(i)).collect(),
            None => Vec::new(),
        };
        ReplayState {
            rows: Vec::new(),
            next: self.next,
            priorities,
            max_priority: self.max_priority,
        }
    }

    /// Number of transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no transition is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Where each field lies in a row.
    pub fn row_layout(&self) -> RowLayout {
        self.row
    }

    /// Whether sampling is prioritized.
    pub fn is_prioritized(&self) -> bool {
        self.per.is_some()
    }

    /// Stores a transition, overwriting the oldest once full; under PER it gets the current
    /// maximum priority (Schaul et al., Algorithm 1 line 6).
    ///
    /// # Panics
    /// If a state's length is not the buffer's.
    pub fn push(&mut self, state: &[f32], next: &[f32], action: usize, reward: f32, discount: f32) {
        let slot = self.next;
        let layout = self.row;
        let (n, len) = (layout.state_len, layout.len());
        let row = &mut self.data[slot * len..(slot + 1) * len];
        row[..n].copy_from_slice(state);
        row[n..2 * n].copy_from_slice(next);
        row[layout.action()] = action as f32;
        row[layout.reward()] = reward;
        row[layout.discount()] = discount;
        if let Some((params, tree)) = &mut self.per {
            tree.set(slot, self.max_priority.powf(params.alpha));
        }
        self.next = (slot + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        self.pushed += 1;
    }

    /// Draws `batch` slots with replacement into `out`: uniformly, or with probability
    /// `P(i) = p_i^alpha / sum_k p_k^alpha` and importance weights
    /// `w_i = (N P(i))^-beta / max_j w_j` (Schaul et al., Eq. 1 and Algorithm 1 line 10).
    ///
    /// # Panics
    /// If the buffer is empty.
    pub fn sample_into(&self, batch: usize, beta: f64, rng: &mut impl rand::Rng, out: &mut Batch) {
        assert!(self.len > 0, "sampling an empty replay buffer");
        out.slots.clear();
        match &self.per {
            None => {
                out.slots
                    .extend((0..batch).map(|_| rng.random_range(0..self.len)));
                out.weights.clear();
                out.weights.resize(batch, 1.0);
            }
            Some((_, tree)) => {
                let total = tree.total();
                out.masses.clear();
                out.masses
                    .extend((0..batch).map(|_| rng.random::<f64>() * total));
                tree.find_prefixes(&mut out.masses, &mut out.slots);
                out.slots
                    .iter_mut()
                    .for_each(|slot| *slot = (*slot).min(self.len - 1));
                out.weights = importance_weights(tree, self.len, &out.slots, beta);
            }
        }
        let layout = self.row;
        let (n, len) = (layout.state_len, layout.len());
        // One read every 64 bytes of the batch's rows first (a row that straddles one more line
        // may leave its last one to the copy): the reads are independent, so their misses
        // overlap, and the copies below find the rows in cache.
        let mut touched = 0.0f32;
        for &slot in &out.slots {
            let row = &self.data[slot * len..(slot + 1) * len];
            touched += row.iter().step_by(16).sum::<f32>();
        }
        std::hint::black_box(touched);
        out.states.resize(2 * batch * n, 0.0);
        out.actions.clear();
        out.rewards.clear();
        out.discounts.clear();
        let (s, s_next) = out.states.split_at_mut(batch * n);
        for (j, &slot) in out.slots.iter().enumerate() {
            let row = &self.data[slot * len..(slot + 1) * len];
            s[j * n..(j + 1) * n].copy_from_slice(&row[..n]);
            s_next[j * n..(j + 1) * n].copy_from_slice(&row[n..2 * n]);
            out.actions.push(row[layout.action()] as usize);
            out.rewards.push(row[layout.reward()]);
            out.discounts.push(row[layout.discount()]);
        }
    }

    /// Sets the priorities of sampled slots to `|delta| + eps` (Algorithm 1 line 12); no-op for
    /// uniform replay.
    pub fn update_priorities(&mut self, slots: &[usize], abs_td: &[f32]) {
        if let Some((params, tree)) = &mut self.per {
            let max_priority = &mut self.max_priority;
            let priorities = abs_td.iter().map(|&td| {
                let p = f64::from(td) + params.eps;
                *max_priority = max_priority.max(p);
                p.powf(params.alpha)
            });
            tree.set_many(slots, priorities, &mut self.scratch_nodes);
        }
    }

    /// A copy of the whole buffer.
    pub fn state(&self) -> ReplayState {
        ReplayState {
            rows: self.rows().to_vec(),
            ..self.state_without_rows()
        }
    }

    /// Refills the buffer from a checkpoint. Errors name what does not fit.
    pub fn restore(&mut self, state: &ReplayState) -> Result<(), String> {
        let row = self.row.len();
        if !state.rows.len().is_multiple_of(row) {
            return Err(format!(
                "replay rows: {} floats is not a whole number of {row}-float rows",
                state.rows.len()
            ));
        }
        let len = state.rows.len() / row;
        if len > self.capacity || state.next >= self.capacity.max(1) {
            return Err(format!(
                "replay holds {len} rows (next {}), more than the capacity {}",
                state.next, self.capacity
            ));
        }
        if self.per.is_some() && state.priorities.len() != len {
            return Err(format!(
                "replay: {} priorities for {len} rows",
                state.priorities.len()
            ));
        }
        if state
            .rows
            .iter()
            .skip(self.row.action())
            .step_by(row)
            .any(|&a| !(0.0..crate::nets::N_ACTIONS as f32).contains(&a) || a.fract() != 0.0)
        {
            return Err("replay: an action outside 0..5".into());
        }
        self.data[..len * row].copy_from_slice(&state.rows);
        if let Some((_, tree)) = &mut self.per {
            for (i, &p) in state.priorities.iter().enumerate() {
                tree.set(i, p);
            }
        }
        self.len = len;
        self.next = state.next;
        self.max_priority = state.max_priority;
        Ok(())
    }
}

/// `w_i = (N P(i))^-beta / max_j w_j`, the maximum over the whole buffer (the smallest priority).
pub fn importance_weights(tree: &SumTree, len: usize, slots: &[usize], beta: f64) -> Vec<f32> {
    let total = tree.total();
    let n = len as f64;
    let max_weight = (n * tree.min() / total).powf(-beta);
    slots
        .iter()
        .map(|&s| ((n * tree.get(s) / total).powf(-beta) / max_weight) as f32)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;

    const S: usize = crate::nets::STATE_LEN;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// After any sequence of sets, every inner node holds the sum and min of its leaves.
        #[test]
        fn totals_stay_right_after_updates(
            cap in 1usize..200,
            ops in proptest::collection::vec((0usize..200, 0.0f64..10.0), 1..300),
        ) {
            let mut tree = SumTree::new(cap);
            let mut shadow = vec![None; cap];
            for (i, v) in ops {
                let i = i % cap;
                tree.set(i, v);
                shadow[i] = Some(v);
            }
            let sum: f64 = shadow.iter().flatten().sum();
            let min = shadow.iter().flatten().cloned().fold(f64::INFINITY, f64::min);
            prop_assert!((tree.total() - sum).abs() <= 1e-9 * sum.max(1.0));
            prop_assert_eq!(tree.min(), min);
            for (i, v) in shadow.iter().enumerate() {
                prop_assert_eq!(tree.get(i), v.unwrap_or(0.0));
            }
        }

        /// The batched descents and repairs ([`SumTree::find_prefixes`], [`SumTree::set_many`])
        /// leave the same leaves and the same tree, bit for bit, as one `find_prefix` and one
        /// `set` at a time (what every committed run was trained with), over rounds of a
        /// training step's draw-then-reprioritise, duplicates in a batch included.
        #[test]
        fn batched_descents_and_repairs_are_the_one_at_a_time_ones(
            cap in 1usize..300,
            rounds in proptest::collection::vec(
                proptest::collection::vec((0.0f64..1.0, 0.0f64..8.0), 1..70),
                1..12,
            ),
        ) {
            let mut one = SumTree::new(cap);
            for i in 0..cap {
                one.set(i, 1.0 + i as f64 * 0.37);
            }
            let mut many = one.clone();
            let (mut leaves, mut nodes) = (Vec::new(), Vec::new());
            for round in rounds {
                let mut masses: Vec<f64> = round.iter().map(|(u, _)| u * one.total()).collect();
                let expected: Vec<usize> = masses.iter().map(|&m| one.find_prefix(m)).collect();
                many.find_prefixes(&mut masses, &mut leaves);
                prop_assert_eq!(&leaves, &expected);
                let leaves: Vec<usize> = leaves.iter().map(|&l| l.min(cap - 1)).collect();
                for (&leaf, (_, value)) in leaves.iter().zip(&round) {
                    one.set(leaf, *value);
                }
                many.set_many(&leaves, round.iter().map(|(_, v)| *v), &mut nodes);
                prop_assert_eq!(
                    one.sum.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    many.sum.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
                );
                prop_assert_eq!(
                    one.min.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    many.min.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
                );
            }
        }

        /// `find_prefix` lands on the leaf whose cumulative interval holds the mass.
        #[test]
        fn prefix_search_matches_a_linear_scan(
            values in proptest::collection::vec(0.0f64..5.0, 1..100),
            u in 0.0f64..1.0,
        ) {
            let mut tree = SumTree::new(values.len());
            for (i, &v) in values.iter().enumerate() {
                tree.set(i, v);
            }
            prop_assume!(tree.total() > 0.0);
            let mass = u * tree.total();
            let got = tree.find_prefix(mass);
            let mut acc = 0.0;
            let mut expected = values.len() - 1;
            for (i, &v) in values.iter().enumerate() {
                if acc + v > mass {
                    expected = i;
                    break;
                }
                acc += v;
            }
            prop_assert_eq!(got, expected);
        }

        /// Sampling frequencies follow `p^alpha / sum p^alpha`, and the IS weights follow
        /// `(N P(i))^-beta / max w`.
        #[test]
        fn sampling_follows_priorities_to_the_alpha(
            priorities in proptest::collection::vec(0.01f32..20.0, 2..12),
            beta in 0.0f64..1.0,
            seed in 0u64..1000,
        ) {
            let n = priorities.len();
            let params = PerParams { alpha: 0.6, eps: 1e-6 };
            let mut replay = Replay::new(16, S, Some(params));
            for k in 0..n {
                let mut state = [0.0f32; S];
                state[0] = k as f32;
                replay.push(&state, &[0.0; S], 0, 0.0, 0.0);
            }
            // Priorities p = |delta| + eps.
            let slots: Vec<usize> = (0..n).collect();
            replay.update_priorities(&slots, &priorities);
            let pa: Vec<f64> = priorities.iter().map(|&d| (f64::from(d) + 1e-6).powf(0.6)).collect();
            let total: f64 = pa.iter().sum();

            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let draws = 20_000;
            let mut counts = vec![0usize; n];
            let mut batch_rows = 0;
            let mut sample = Batch::default();
            while batch_rows < draws {
                replay.sample_into(500, beta, &mut rng, &mut sample);
                let w = &sample.weights;
                for (j, &slot) in sample.slots.iter().enumerate() {
                    counts[slot] += 1;
                    // The row really is the one in that slot.
                    prop_assert_eq!(sample.states[j * S] as usize, slot);
                    let p_min = pa.iter().cloned().fold(f64::INFINITY, f64::min) / total;
                    let expected = (n as f64 * pa[slot] / total).powf(-beta)
                        / (n as f64 * p_min).powf(-beta);
                    prop_assert!((f64::from(w[j]) - expected).abs() < 1e-4 * expected.max(1.0),
                        "weight {} vs {}", w[j], expected);
                }
                batch_rows += 500;
            }
            for k in 0..n {
                let expected = pa[k] / total;
                let got = counts[k] as f64 / draws as f64;
                // 5 standard deviations of a binomial proportion, plus a little slack.
                let sd = (expected * (1.0 - expected) / draws as f64).sqrt();
                prop_assert!((got - expected).abs() <= 5.0 * sd + 1e-3,
                    "slot {k}: frequency {got:.4}, expected {expected:.4}");
            }
        }
    }

    #[test]
    fn new_transitions_get_the_max_priority_and_the_ring_wraps() {
        let params = PerParams {
            alpha: 0.6,
            eps: 1e-6,
        };
        let mut replay = Replay::new(3, S, Some(params));
        let zero = [0.0f32; S];
        replay.push(&zero, &zero, 0, 0.0, 0.0);
        replay.push(&zero, &zero, 0, 0.0, 0.0);
        replay.update_priorities(&[0], &[4.0]);
        replay.push(&zero, &zero, 0, 0.0, 0.0);
        let (_, tree) = replay.per.as_ref().unwrap();
        let p4 = (4.0f64 + 1e-6).powf(0.6);
        assert!((tree.get(0) - p4).abs() < 1e-12);
        assert_eq!(tree.get(1), 1.0, "inserted before the max rose");
        assert!(
            (tree.get(2) - p4).abs() < 1e-12,
            "inserted at the max priority"
        );
        replay.push(&zero, &zero, 0, 0.0, 0.0);
        assert_eq!(replay.len(), 3);
        assert_eq!(replay.next, 1, "wrapped to slot 0 then moved on");
    }

    #[test]
    fn state_round_trips() {
        let params = PerParams {
            alpha: 0.6,
            eps: 1e-6,
        };
        let mut replay = Replay::new(10, S, Some(params));
        for k in 0..4 {
            let mut state = [0.0f32; S];
            state[3] = k as f32;
            replay.push(&state, &state, 1, -(k as f32), 0.5);
        }
        let row = &replay.state().rows[..replay.row_layout().len()];
        assert_eq!(row[replay.row_layout().action()], 1.0);
        assert_eq!(row[replay.row_layout().discount()], 0.5);
        replay.update_priorities(&[2], &[9.0]);
        let state = replay.state();
        let mut other = Replay::new(10, S, Some(params));
        other.restore(&state).unwrap();
        let again = other.state();
        assert_eq!(again.rows, state.rows);
        assert_eq!(again.priorities, state.priorities);
        assert_eq!(again.next, 4);
        assert_eq!(again.max_priority, state.max_priority);
        assert!(Replay::new(2, S, Some(params)).restore(&state).is_err());
        // Rows of the other state layout do not fit.
        assert!(
            Replay::new(10, S + 8, Some(params))
                .restore(&state)
                .is_err()
        );
    }

    #[test]
    fn written_since_names_the_ring_slots_stored_after_the_mark() {
        let mut replay = Replay::new(8, 2, None);
        let push = |r: &mut Replay, k: usize| {
            for _ in 0..k {
                r.push(&[0.0, 0.0], &[0.0, 0.0], 1, 0.0, 0.9);
            }
        };
        push(&mut replay, 3);
        let mark = replay.mark();
        assert!(!replay.written_since(mark, 0..8), "nothing since");
        push(&mut replay, 6); // slots 3..8, then 0 (wrapped)
        assert!(replay.written_since(mark, 0..1));
        assert!(!replay.written_since(mark, 1..3));
        assert!(replay.written_since(mark, 2..4));
        assert!(replay.written_since(mark, 7..8));
        assert!(!replay.written_since(mark, 2..2));
        // A whole ring since: every slot.
        let mark = replay.mark();
        push(&mut replay, 8);
        assert!(replay.written_since(mark, 5..6));
        assert_eq!(replay.rows().len(), 8 * replay.row_layout().len());
        assert!(replay.state_without_rows().rows.is_empty());
    }
}
