//! Goal spawning (docs/SPEC.md section 4): the ROBOTIS stage 1-3 grid rule and the stage 4 list
//! rule.
//!
//! ROBOTIS draws grid goals by rejection sampling (x and y each uniform over the grid, redrawn
//! while rejected). Drawing one point uniformly from the admissible points gives the same
//! distribution in one draw and cannot loop forever; that is what [`GoalSpawner::respawn`] does.

use rand::RngExt;

use crate::scenario::{GoalRule, Motion, Obstacle};

/// Slack for the inclusive/exclusive box tests, so that grid values such as 1.0 - 0.6 = 0.39999998
/// in f32 are treated as the 0.4 they stand for (ROBOTIS computes in f64 from tenths).
const BOX_EPS: f32 = 1e-5;

/// True when `p` lies within the inclusive box of half-width `h` around `c`.
fn in_box_inclusive(p: [f32; 2], c: [f32; 2], h: f32) -> bool {
    (p[0] - c[0]).abs() <= h + BOX_EPS && (p[1] - c[1]).abs() <= h + BOX_EPS
}

/// True when `p` lies within the exclusive box of half-width `h` around `c`.
fn in_box_exclusive(p: [f32; 2], c: [f32; 2], h: f32) -> bool {
    (p[0] - c[0]).abs() < h - BOX_EPS && (p[1] - c[1]).abs() < h - BOX_EPS
}

/// True when `p` lies within `h` (inclusive) of the circle an orbiting obstacle's centre runs on.
fn on_orbit(p: [f32; 2], o: &Obstacle, h: f32) -> bool {
    let Motion::Orbit { center, .. } = o.motion else {
        return false;
    };
    let radius = (o.center[0] - center[0]).hypot(o.center[1] - center[1]);
    ((p[0] - center[0]).hypot(p[1] - center[1]) - radius).abs() <= h + BOX_EPS
}

/// True when the static part of the grid rule rejects `p`: near an obstacle's start position, an
/// `avoid` point, or (with `orbit_clearance` > 0) an orbit.
fn statically_rejected(
    p: [f32; 2],
    obstacles: &[Obstacle],
    clearance: f32,
    avoid: &[[f32; 2]],
    orbit_clearance: f32,
) -> bool {
    obstacles
        .iter()
        .any(|o| in_box_inclusive(p, o.center, clearance))
        || avoid.iter().any(|a| in_box_inclusive(p, *a, clearance))
        || (orbit_clearance > 0.0 && obstacles.iter().any(|o| on_orbit(p, o, orbit_clearance)))
}

/// The grid points that the static part of the grid rule admits (not near an obstacle's start
/// position, an `avoid` point or an orbit), in row-major order. Empty for a list rule.
pub fn admissible_grid(rule: &GoalRule, obstacles: &[Obstacle]) -> Vec<[f32; 2]> {
    let GoalRule::Grid {
        grid,
        clearance,
        avoid,
        orbit_clearance,
        ..
    } = rule
    else {
        return Vec::new();
    };
    let mut out = Vec::with_capacity(grid.len() * grid.len());
    for &x in grid {
        for &y in grid {
            let p = [x, y];
            if !statically_rejected(p, obstacles, *clearance, avoid, *orbit_clearance) {
                out.push(p);
            }
        }
    }
    out
}

/// True when the grid rule accepts `p` as the goal after `previous` (used by tests and the
/// spawner).
pub fn grid_accepts(
    rule: &GoalRule,
    obstacles: &[Obstacle],
    previous: [f32; 2],
    p: [f32; 2],
) -> bool {
    let GoalRule::Grid {
        clearance,
        avoid,
        previous_clearance,
        orbit_clearance,
        ..
    } = rule
    else {
        return false;
    };
    !statically_rejected(p, obstacles, *clearance, avoid, *orbit_clearance)
        && !in_box_exclusive(p, previous, *previous_clearance)
}

/// Draws the goals of one environment.
#[derive(Clone, Debug)]
pub struct GoalSpawner {
    rule: GoalRule,
    /// Grid rule: the statically admissible points. List rule: the list as points.
    points: Vec<[f32; 2]>,
    /// Scratch buffer for the points admissible after the previous goal.
    scratch: Vec<[f32; 2]>,
    /// Index of the current goal in `points` (list rule only).
    last_index: usize,
}

impl GoalSpawner {
    /// A spawner for `rule`; grid rejection uses the obstacles' start positions (docs/SPEC.md
    /// section 4).
    pub fn new(rule: &GoalRule, obstacles: &[Obstacle]) -> Self {
        let points = match rule {
            GoalRule::Grid { .. } => admissible_grid(rule, obstacles),
            GoalRule::List { x, y, .. } => x.iter().zip(y).map(|(&x, &y)| [x, y]).collect(),
        };
        Self {
            rule: rule.clone(),
            scratch: Vec::with_capacity(points.len()),
            points,
            last_index: 0,
        }
    }

    /// The first goal of an episode (fixed by the scenario); resets the "previous index" of a list.
    pub fn first(&mut self) -> [f32; 2] {
        match &self.rule {
            GoalRule::Grid { first, .. } => *first,
            GoalRule::List { first_index, .. } => {
                // Validated scenarios have `first_index < len`; a hand-built one falls back to 0.
                self.last_index = if *first_index < self.points.len() {
                    *first_index
                } else {
                    0
                };
                self.points
                    .get(self.last_index)
                    .copied()
                    .unwrap_or_default()
            }
        }
    }

    /// Index in the list of the current goal (list rule; 0 for a grid).
    pub fn last_index(&self) -> usize {
        self.last_index
    }

    /// Draws the goal that follows `previous`.
    ///
    /// Grid: uniform over the admissible points outside the previous goal's box; if the previous
    /// goal's box covers all of them (only possible in a user's tiny world), uniform over the
    /// statically admissible points. List: uniform over the indices other than the current one.
    pub fn respawn(&mut self, previous: [f32; 2], rng: &mut impl rand::Rng) -> [f32; 2] {
        match &self.rule {
            GoalRule::Grid {
                previous_clearance, ..
            } => {
                self.scratch.clear();
                let h = *previous_clearance;
                self.scratch.extend(
                    self.points
                        .iter()
                        .copied()
                        .filter(|&p| !in_box_exclusive(p, previous, h)),
                );
                let pool = if self.scratch.is_empty() {
                    &self.points
                } else {
                    &self.scratch
                };
                if pool.is_empty() {
                    return previous; // only a hand-built scenario (validation refuses it)
                }
                pool[rng.random_range(0..pool.len())]
            }
            GoalRule::List { .. } => {
                let n = self.points.len();
                if n < 2 {
                    return previous; // only a hand-built scenario (validation refuses it)
                }
                let mut i = rng.random_range(0..n - 1);
                if i >= self.last_index {
                    i += 1;
                }
                self.last_index = i;
                self.points[i]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn grid_draws_obey_every_rejection_rule_and_cover_the_admissible_set() {
        let s = Scenario::builtin("static").unwrap();
        let mut sp = GoalSpawner::new(&s.goals, &s.obstacles);
        let admissible = admissible_grid(&s.goals, &s.obstacles);
        // 25 x 25 grid minus five 9 x 9 boxes (origin and four cylinders); each cylinder's box
        // shares a 3 x 3 corner ([0.2, 0.4] x [0.2, 0.4] mirrored) with the origin's.
        assert_eq!(admissible.len(), 625 - 5 * 81 + 4 * 9);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut prev = sp.first();
        let mut seen = std::collections::HashSet::new();
        for _ in 0..20_000 {
            let g = sp.respawn(prev, &mut rng);
            assert!(
                grid_accepts(&s.goals, &s.obstacles, prev, g),
                "{g:?} after {prev:?}"
            );
            for o in &s.obstacles {
                assert!(
                    (g[0] - o.center[0]).abs() > 0.4 + 1e-6
                        || (g[1] - o.center[1]).abs() > 0.4 + 1e-6
                );
            }
            assert!(
                g[0].abs() > 0.4 + 1e-6 || g[1].abs() > 0.4 + 1e-6,
                "{g:?} near origin"
            );
            assert!((g[0] - prev[0]).abs() >= 1.0 - 1e-6 || (g[1] - prev[1]).abs() >= 1.0 - 1e-6);
            seen.insert((g[0].to_bits(), g[1].to_bits()));
            prev = g;
        }
        assert_eq!(
            seen.len(),
            admissible.len(),
            "every admissible point is eventually drawn"
        );
    }

    #[test]
    fn orbit_clearance_keeps_goals_off_the_cylinders_path() {
        let s = Scenario::builtin("dynamic-robotis").unwrap();
        let orbit_radius = 0.6f32.hypot(0.6);
        let admissible = admissible_grid(&s.goals, &s.obstacles);
        assert!(admissible.len() > 100, "{}", admissible.len());
        for p in &admissible {
            assert!((p[0].hypot(p[1]) - orbit_radius).abs() > 0.3, "{p:?}");
        }
        // The paper's (b) has goals on the path (no orbit clearance).
        let paper = Scenario::builtin("dynamic").unwrap();
        let on_path = admissible_grid(&paper.goals, &paper.obstacles)
            .iter()
            .filter(|p| (p[0].hypot(p[1]) - orbit_radius).abs() <= 0.3)
            .count();
        assert!(on_path > 0);
        let first = GoalSpawner::new(&s.goals, &s.obstacles).first();
        assert!((first[0].hypot(first[1]) - orbit_radius).abs() > 0.3);
    }

    #[test]
    fn list_never_repeats_an_index_twice_running_and_uses_all() {
        let s = Scenario::builtin("complex").unwrap();
        let mut sp = GoalSpawner::new(&s.goals, &s.obstacles);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        assert_eq!(sp.first(), [0.6, 0.0]);
        let mut prev_index = sp.last_index();
        let mut counts = [0usize; 13];
        let mut prev = [0.6, 0.0];
        for _ in 0..13_000 {
            prev = sp.respawn(prev, &mut rng);
            assert_ne!(sp.last_index(), prev_index);
            counts[sp.last_index()] += 1;
            prev_index = sp.last_index();
        }
        assert!(counts.iter().all(|&c| c > 800), "{counts:?}");
    }
}
