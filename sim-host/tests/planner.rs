//! The planner on the `rooms` builtin (docs/SPEC.md section 11): every goal is clear and
//! reachable, paths between rooms go through the doors' middles and keep clear of every wall,
//! and most goals are out of the robot's sight from the goal before.

use sim_host::planner::{PLANNER_MARGIN, Planner, PlannerParams, static_clearance};
use sim_host::scenario::GoalRule;
use sim_host::{EnvParams, Scenario};

fn rooms() -> Scenario {
    Scenario::builtin("rooms").unwrap()
}

fn goals(s: &Scenario) -> Vec<[f32; 2]> {
    match &s.goals {
        GoalRule::List { x, y, .. } => x.iter().zip(y).map(|(&x, &y)| [x, y]).collect(),
        GoalRule::Grid { .. } => panic!("rooms has a goal list"),
    }
}

fn start(s: &Scenario) -> [f32; 2] {
    [s.robot.start.x, s.robot.start.y]
}

fn length(path: &[[f32; 2]]) -> f32 {
    path.windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

/// The least clearance along `path`, its segments sampled every centimetre.
fn least_clearance(s: &Scenario, path: &[[f32; 2]]) -> f32 {
    let mut least = f32::INFINITY;
    for w in path.windows(2) {
        let n = ((w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) / 0.01)
            .ceil()
            .max(1.0) as usize;
        for i in 0..=n {
            let t = i as f32 / n as f32;
            let p = [
                w[0][0] + t * (w[1][0] - w[0][0]),
                w[0][1] + t * (w[1][1] - w[0][1]),
            ];
            least = least.min(static_clearance(s, p));
        }
    }
    least
}

/// The inner walls as lines: the axis their line runs across (0: x = `at`, 1: y = `at`), `at`,
/// the span along the line they stand on, and the middles of their doors (rooms.toml's comment).
const LINES: [(usize, f32, [f32; 2], &[f32]); 4] = [
    (1, 0.8, [-6.0, 6.0], &[-3.0, 1.0, 3.5]),
    (1, -0.8, [-6.0, 6.0], &[-1.2, 2.5]),
    (0, -2.0, [0.8, 4.0], &[2.8]),
    (0, 0.0, [-4.0, -0.8], &[-3.0]),
];

/// Where `path` crosses the line `p[axis] = at`: the other coordinate of each crossing.
fn crossings(path: &[[f32; 2]], axis: usize, at: f32) -> Vec<f32> {
    let other = 1 - axis;
    path.windows(2)
        .filter(|w| (w[0][axis] - at) * (w[1][axis] - at) < 0.0)
        .map(|w| {
            let t = (at - w[0][axis]) / (w[1][axis] - w[0][axis]);
            w[0][other] + t * (w[1][other] - w[0][other])
        })
        .collect()
}

/// The doors `path` goes through (line index, door middle), each checked to be crossed within
/// 0.15 m of its middle: no path crosses an inner wall but through a door.
fn doors(path: &[[f32; 2]]) -> Vec<(usize, f32)> {
    let mut out = Vec::new();
    for (i, &(axis, at, span, middles)) in LINES.iter().enumerate() {
        for c in crossings(path, axis, at) {
            if c <= span[0] || c >= span[1] {
                continue;
            }
            let door = middles.iter().copied().find(|m| (c - m).abs() < 0.5);
            let door = door.unwrap_or_else(|| panic!("through line {i}'s wall at {c}"));
            assert!(
                (c - door).abs() < 0.15,
                "line {i}: door {door} crossed at {c}"
            );
            out.push((i, door));
        }
    }
    out
}

#[test]
fn every_goal_is_clear_and_reachable_from_the_start() {
    let s = rooms();
    let planner = Planner::new(&s, PlannerParams::default());
    let goals = goals(&s);
    assert_eq!(goals.len(), 14);
    for (i, &g) in goals.iter().enumerate() {
        assert!(static_clearance(&s, g) >= 0.44, "goal {i} {g:?}");
        let path = planner
            .plan(start(&s), g)
            .unwrap_or_else(|e| panic!("goal {i}: {e}"));
        assert_eq!(*path.last().unwrap(), g);
    }
    // A floor larger than the LIDAR's range: 12 x 8 m inside the outer walls.
    let (x0, y0, x1, y1) = s.bounds();
    assert!(x1 - x0 >= 12.0 && y1 - y0 >= 8.0, "{:?}", s.bounds());
}

#[test]
fn a_path_from_room_to_room_goes_through_the_middles_of_the_doors() {
    let s = rooms();
    let planner = Planner::new(&s, PlannerParams::default());
    let p = planner.params();
    let g = goals(&s);
    // A (goal 0) to E (goal 13).
    let path = planner.plan(g[0], g[13]).unwrap();
    assert_eq!((path[0], *path.last().unwrap()), (g[0], g[13]));
    // Through B: A's door to B, B's door to the hallway, E's door (in `LINES`' order).
    assert_eq!(doors(&path), vec![(0, 1.0), (1, 2.5), (2, 2.8)]);
    // Never within the lethal distance less the grid's slack, so never within the collision
    // distance; and no longer than the way round needs.
    let least = least_clearance(&s, &path);
    assert!(least > p.lethal_distance - PLANNER_MARGIN, "{least}");
    assert!(least > EnvParams::default().collision_distance, "{least}");
    assert!(length(&path) < 15.0, "{}", length(&path));
    for w in path.windows(2) {
        let step = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        assert!((0.07..=0.1 + 1e-4).contains(&step), "{step}");
    }
}

#[test]
fn every_path_between_goals_keeps_clear_of_the_walls() {
    let s = rooms();
    let planner = Planner::new(&s, PlannerParams::default());
    let g = goals(&s);
    for i in 0..g.len() {
        let j = (i + 5) % g.len();
        let path = planner.plan(g[i], g[j]).unwrap();
        let least = least_clearance(&s, &path);
        assert!(
            least > planner.params().lethal_distance - PLANNER_MARGIN,
            "{i} -> {j}: {least}"
        );
        doors(&path);
        let straight = (g[j][0] - g[i][0]).hypot(g[j][1] - g[i][1]);
        assert!(length(&path) >= straight - 1e-3);
    }
}

#[test]
fn most_goals_are_out_of_sight_of_the_goal_before() {
    // In sight: within the LIDAR's 3.5 m and no wall or shape on the straight line (sampled
    // every centimetre). The scenario file's comment counts 8 of the 182 ordered pairs.
    let s = rooms();
    let g = goals(&s);
    let mut seen = 0;
    for (i, a) in g.iter().enumerate() {
        for (j, b) in g.iter().enumerate() {
            let near = (b[0] - a[0]).hypot(b[1] - a[1]) < 3.5;
            if i != j && near && least_clearance(&s, &[*a, *b]) > 0.0 {
                seen += 1;
            }
        }
    }
    assert_eq!(seen, 8);
}
