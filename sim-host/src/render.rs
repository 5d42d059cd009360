//! Pictures of a scenario (`sim-host render`): walls, obstacles and how they move, goal spots, the
//! LIDAR rays from the start pose, and optionally robot paths read from a trajectory CSV
//! (format: the crate README, section "Trajectory CSV").

use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf32;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use policy_core::state::{N_RAYS, Pose};

use crate::env::{Env, EnvParams};
use crate::goals::admissible_grid;
use crate::scenario::{GoalRule, Motion, Obstacle, Scenario, wall_corners};
use crate::trajectory::Trajectory;
use crate::world::World;

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// plotters failed (font, encoder, file).
    #[error("drawing failed: {0}")]
    Draw(String),
}

fn draw_err<E: std::fmt::Display>(e: E) -> RenderError {
    RenderError::Draw(e.to_string())
}

const WALL: RGBColor = RGBColor(90, 90, 90);
const CYL_STATIC: RGBColor = RGBColor(70, 110, 180);
const CYL_ORBIT: RGBColor = RGBColor(40, 150, 200);
const CYL_WALK: RGBColor = RGBColor(230, 130, 30);
const PERSON: RGBColor = RGBColor(200, 60, 140);
const GOAL: RGBColor = RGBColor(30, 150, 60);
const RAY: RGBColor = RGBColor(220, 40, 40);
const ROBOT: RGBColor = RGBColor(20, 20, 20);
const TRAJ_GOAL: RGBColor = RGBColor(200, 0, 160);
/// Episode paths: none of them the rays' red, the goals' green or the cylinders' blues.
const PATH_COLORS: [RGBColor; 8] = [
    RGBColor(110, 40, 190),
    RGBColor(200, 110, 0),
    RGBColor(0, 120, 120),
    RGBColor(140, 70, 30),
    RGBColor(120, 120, 0),
    RGBColor(230, 60, 150),
    RGBColor(60, 60, 60),
    RGBColor(0, 80, 200),
];

fn circle_pts(c: (f32, f32), r: f32, n: usize) -> Vec<(f32, f32)> {
    (0..n)
        .map(|k| {
            let a = k as f32 * core::f32::consts::TAU / n as f32;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect()
}

/// A polyline or polygon in metres.
type Points = Vec<(f32, f32)>;

/// A small arrow from `from` along unit direction `dir`, `len` long (m): its shaft and its head.
fn arrow(from: (f32, f32), dir: (f32, f32), len: f32) -> (Points, Points) {
    let tip = (from.0 + dir.0 * len, from.1 + dir.1 * len);
    let head = 0.35 * len.min(0.2);
    let back = (tip.0 - dir.0 * head, tip.1 - dir.1 * head);
    let n = (-dir.1, dir.0);
    (
        vec![from, back],
        vec![
            tip,
            (back.0 + n.0 * head * 0.5, back.1 + n.1 * head * 0.5),
            (back.0 - n.0 * head * 0.5, back.1 - n.1 * head * 0.5),
        ],
    )
}

/// One legend entry: how to draw its symbol, and its text.
enum Symbol {
    Fill(RGBColor),
    Ring(RGBColor),
    Line(RGBColor),
    Dot(RGBColor),
    Cross(RGBColor),
    Triangle(RGBColor),
    /// A scale bar this many pixels long.
    Scale(i32),
}

/// Draws `scenario` (and `trajectory`, if any) to a PNG of `size` x `size` pixels of map plus a
/// legend panel on the right.
pub fn render(
    scenario: &Scenario,
    params: &EnvParams,
    trajectory: Option<&Trajectory>,
    out: &Path,
    size: u32,
) -> Result<(), RenderError> {
    let size = size.max(300);
    // Wide enough for the legend's longest line at the legend's font size (size / 55).
    let panel = (size * 2 / 5).max((size / 55).max(10) * 26);
    let root = BitMapBackend::new(out, (size + panel, size)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let (map_area, legend_area) = root.split_horizontally(size);
    let legend = draw_map(&map_area, scenario, params, trajectory)?;
    draw_legend(&legend_area, scenario, trajectory, &legend, size)?;
    root.present().map_err(draw_err)?;
    Ok(())
}

/// The environment as it is now, as `size` x `size` RGB pixels (row-major, 3 bytes a pixel): walls,
/// cylinders where they are, the current goal, the robot and its last LIDAR scan. No text, so it
/// needs no font and costs about a millisecond (the Python env's `render()`).
pub fn render_frame(env: &Env, size: u32) -> Result<Vec<u8>, RenderError> {
    let size = size.max(16);
    let mut pixels = vec![0u8; size as usize * size as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (size, size)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let scenario = env.world_scenario();
        let (x0, y0, x1, y1) = scenario.bounds();
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let half = 0.5 * (x1 - x0).max(y1 - y0) + 0.05;
        let mut chart = ChartBuilder::on(&root)
            .build_cartesian_2d((cx - half)..(cx + half), (cy - half)..(cy + half))
            .map_err(draw_err)?;
        chart
            .draw_series(scenario.walls.iter().map(|w| {
                let corners: Vec<(f32, f32)> =
                    wall_corners(w).iter().map(|c| (c[0], c[1])).collect();
                Polygon::new(corners, WALL.filled())
            }))
            .map_err(draw_err)?;
        let world = env.world();
        chart
            .draw_series(scenario.obstacles.iter().enumerate().map(|(i, o)| {
                let color = obstacle_color(&o.motion);
                let [x, y] = world.obstacle_position(i);
                Polygon::new(circle_pts((x, y), o.radius, 48), color.filled())
            }))
            .map_err(draw_err)?;
        let obs = env.observation();
        let pose = obs.pose;
        chart
            .draw_series(obs.ranges.iter().enumerate().map(|(i, &r)| {
                let a = pose.yaw + i as f32 * core::f32::consts::TAU / N_RAYS as f32;
                let end = (pose.x + r * a.cos(), pose.y + r * a.sin());
                PathElement::new(vec![(pose.x, pose.y), end], RAY.mix(0.5).stroke_width(1))
            }))
            .map_err(draw_err)?;
        let goal_ring = circle_pts(obs.goal, env.params().goal_radius, 32);
        chart
            .draw_series([Polygon::new(goal_ring, GOAL.mix(0.5).filled())])
            .map_err(draw_err)?;
        draw_robot(&mut chart, pose, env.params().robot_radius)?;
        root.present().map_err(draw_err)?;
    }
    Ok(pixels)
}

/// A chart in metres on both axes.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf32, RangedCoordf32>>;

/// The legend panel's entries, in the order the map's layers added them.
type Legend = Vec<(Symbol, String)>;

/// The colour of a cylinder that moves by `motion`.
fn obstacle_color(motion: &Motion) -> RGBColor {
    match motion {
        Motion::Static => CYL_STATIC,
        Motion::Orbit { .. } => CYL_ORBIT,
        Motion::RandomWalk { .. } => CYL_WALK,
        Motion::Pedestrian { .. } => PERSON,
    }
}

/// Draws the map layer by layer (each later one over the earlier ones) and returns the legend.
fn draw_map(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    scenario: &Scenario,
    params: &EnvParams,
    trajectory: Option<&Trajectory>,
) -> Result<Legend, RenderError> {
    let (x0, y0, x1, y1) = scenario.bounds();
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let half = 0.5 * (x1 - x0).max(y1 - y0) + 0.15;
    let font = size_font(area);
    let mut chart = map_chart(area, (cx, cy), half, font)?;
    let mut legend = Vec::new();
    draw_walls(&mut chart, scenario, &mut legend)?;
    draw_goal_spots(&mut chart, scenario, font, &mut legend)?;
    draw_obstacles(&mut chart, &scenario.obstacles)?;
    legend.extend(obstacle_legend(&scenario.obstacles));
    draw_start_rays(&mut chart, scenario, params, &mut legend)?;
    if let Some(t) = trajectory {
        draw_trajectory(&mut chart, t, &mut legend)?;
    }

    // The robot at its start pose.
    draw_robot(&mut chart, scenario.robot.start, params.robot_radius)?;
    legend.push((
        Symbol::Ring(ROBOT),
        format!("robot start (r = {} m)", params.robot_radius),
    ));

    // Pixels per metre, for the scale bar in the legend panel.
    let (px0, _) = chart.backend_coord(&(cx, cy));
    let (px1, _) = chart.backend_coord(&(cx + 1.0, cy));
    legend.push((Symbol::Scale((px1 - px0).max(1)), "1 m".into()));
    Ok(legend)
}

/// The map's axes and grid: a square `half` (m) either side of `centre`, labels at `font` px.
fn map_chart<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    (cx, cy): (f32, f32),
    half: f32,
    font: u32,
) -> Result<Chart<'a, BitMapBackend<'b>>, RenderError> {
    let label_area = font * 3;
    let mut chart = ChartBuilder::on(area)
        .margin(font)
        .x_label_area_size(label_area)
        .y_label_area_size(label_area)
        .build_cartesian_2d((cx - half)..(cx + half), (cy - half)..(cy + half))
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .x_labels(11)
        .y_labels(11)
        .label_style(("sans-serif", font))
        .axis_desc_style(("sans-serif", font + 2))
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(225, 225, 225))
        .x_label_formatter(&|v| format!("{v:.1}"))
        .y_label_formatter(&|v| format!("{v:.1}"))
        .draw()
        .map_err(draw_err)?;
    Ok(chart)
}

/// The walls, filled.
fn draw_walls(
    chart: &mut Chart<'_, BitMapBackend<'_>>,
    scenario: &Scenario,
    legend: &mut Legend,
) -> Result<(), RenderError> {
    chart
        .draw_series(scenario.walls.iter().map(|w| {
            Polygon::new(
                wall_corners(w)
                    .iter()
                    .map(|c| (c[0], c[1]))
                    .collect::<Vec<_>>(),
                WALL.filled(),
            )
        }))
        .map_err(draw_err)?;
    legend.push((Symbol::Fill(WALL), "wall".to_string()));
    Ok(())
}

/// The goal spots: the grid rule's admissible points and first goal, or the list's numbered goals.
fn draw_goal_spots(
    chart: &mut Chart<'_, BitMapBackend<'_>>,
    scenario: &Scenario,
    font: u32,
    legend: &mut Legend,
) -> Result<(), RenderError> {
    match &scenario.goals {
        GoalRule::Grid { first, .. } => {
            let pts = admissible_grid(&scenario.goals, &scenario.obstacles);
            chart
                .draw_series(
                    pts.iter()
                        .map(|p| Circle::new((p[0], p[1]), 2, GOAL.mix(0.45).filled())),
                )
                .map_err(draw_err)?;
            legend.push((Symbol::Dot(GOAL), "possible goal (grid rule)".into()));
            chart
                .draw_series([Circle::new((first[0], first[1]), 9, GOAL.stroke_width(3))])
                .map_err(draw_err)?;
            legend.push((Symbol::Ring(GOAL), "first goal".into()));
        }
        GoalRule::List { x, y, first_index } => {
            let fs = font - 2;
            for (i, (&gx, &gy)) in x.iter().zip(y).enumerate() {
                let w = if i == *first_index { 3 } else { 2 };
                chart
                    .draw_series([Circle::new((gx, gy), 9, GOAL.stroke_width(w))])
                    .map_err(draw_err)?;
                chart
                    .draw_series([Text::new(
                        format!("{i}"),
                        (gx + 0.07, gy + 0.07),
                        ("sans-serif", fs).into_font().color(&GOAL),
                    )])
                    .map_err(draw_err)?;
            }
            legend.push((
                Symbol::Ring(GOAL),
                format!("goal list (number = index, first {first_index})"),
            ));
        }
    }
    Ok(())
}

/// The cylinders at their start, each orbiter over its dashed path and an arrow of its way round.
fn draw_obstacles(
    chart: &mut Chart<'_, BitMapBackend<'_>>,
    obstacles: &[Obstacle],
) -> Result<(), RenderError> {
    for o in obstacles {
        let c = (o.center[0], o.center[1]);
        let color = obstacle_color(&o.motion);
        if let Motion::Orbit {
            center,
            angular_speed,
        } = o.motion
        {
            draw_orbit(chart, o, center, angular_speed, color)?;
        }
        chart
            .draw_series([Polygon::new(circle_pts(c, o.radius, 64), color.filled())])
            .map_err(draw_err)?;
    }
    Ok(())
}

/// The dashed path of `o` orbiting `center`, and an arrow beside it along its way round.
fn draw_orbit(
    chart: &mut Chart<'_, BitMapBackend<'_>>,
    o: &Obstacle,
    center: [f32; 2],
    angular_speed: f32,
    color: RGBColor,
) -> Result<(), RenderError> {
    let c = (o.center[0], o.center[1]);
    let r = (c.0 - center[0]).hypot(c.1 - center[1]);
    let mut path = circle_pts((center[0], center[1]), r, 120);
    path.push(path[0]);
    chart
        .draw_series([DashedPathElement::new(
            path,
            6,
            5,
            color.mix(0.6).stroke_width(1),
        )])
        .map_err(draw_err)?;
    let a = (c.1 - center[1]).atan2(c.0 - center[0]);
    let sgn = angular_speed.signum();
    let dir = (-a.sin() * sgn, a.cos() * sgn);
    let start = (
        c.0 + dir.0 * (o.radius + 0.02),
        c.1 + dir.1 * (o.radius + 0.02),
    );
    let (shaft, head) = arrow(start, dir, 0.22);
    chart
        .draw_series([PathElement::new(shaft, color.stroke_width(2))])
        .map_err(draw_err)?;
    chart
        .draw_series([Polygon::new(head, color.filled())])
        .map_err(draw_err)?;
    Ok(())
}

/// One legend entry per kind of cylinder motion present, with the first one's speed.
fn obstacle_legend(obstacles: &[Obstacle]) -> Legend {
    let mut legend = Vec::new();
    if obstacles.iter().any(|o| matches!(o.motion, Motion::Static)) {
        legend.push((Symbol::Fill(CYL_STATIC), "cylinder (fixed)".into()));
    }
    let orbit_speed = obstacles.iter().find_map(|o| match o.motion {
        Motion::Orbit { angular_speed, .. } => Some(angular_speed),
        _ => None,
    });
    if let Some(w) = orbit_speed {
        legend.push((
            Symbol::Fill(CYL_ORBIT),
            format!("cylinder orbiting, {w:.2} rad/s (start)"),
        ));
    }
    let walk_speed = obstacles.iter().find_map(|o| match o.motion {
        Motion::RandomWalk { speed, .. } => Some(speed),
        _ => None,
    });
    if let Some(v) = walk_speed {
        legend.push((
            Symbol::Fill(CYL_WALK),
            format!("cylinder on random walk, {v:.2} m/s (start)"),
        ));
    }
    if obstacles
        .iter()
        .any(|o| matches!(o.motion, Motion::Pedestrian { .. }))
    {
        let sees = obstacles.iter().any(|o| {
            matches!(
                o.motion,
                Motion::Pedestrian {
                    sees_robot: true,
                    ..
                }
            )
        });
        legend.push((
            Symbol::Fill(PERSON),
            format!(
                "pedestrian (ORCA, start){}",
                if sees {
                    ""
                } else {
                    ", robot invisible to them"
                }
            ),
        ));
    }
    legend
}

/// The LIDAR rays from the start pose (noise-free), ray 0 bold, a dot where a ray hits.
fn draw_start_rays(
    chart: &mut Chart<'_, BitMapBackend<'_>>,
    scenario: &Scenario,
    params: &EnvParams,
    legend: &mut Legend,
) -> Result<(), RenderError> {
    let start = scenario.robot.start;
    let world = World::new(scenario, params.robot_radius);
    let mut ranges = [0.0f32; N_RAYS];
    let hits = world.cast_rays(start, params.lidar.range_max, &mut ranges);
    for (i, &r) in ranges.iter().enumerate() {
        let a = start.yaw + i as f32 * core::f32::consts::TAU / N_RAYS as f32;
        let end = (start.x + r * a.cos(), start.y + r * a.sin());
        let style = if i == 0 {
            RAY.stroke_width(2)
        } else {
            RAY.mix(0.55).stroke_width(1)
        };
        chart
            .draw_series([PathElement::new(vec![(start.x, start.y), end], style)])
            .map_err(draw_err)?;
        if hits[i] {
            chart
                .draw_series([Circle::new(end, 3, RAY.filled())])
                .map_err(draw_err)?;
        }
    }
    legend.push((
        Symbol::Line(RAY),
        format!("LIDAR rays from start ({N_RAYS}, ray 0 bold)"),
    ));
    Ok(())
}

/// Each episode's path with a cross at its end (the first 8 named in the legend), then the goals
/// the trajectory records.
fn draw_trajectory(
    chart: &mut Chart<'_, BitMapBackend<'_>>,
    t: &Trajectory,
    legend: &mut Legend,
) -> Result<(), RenderError> {
    let n = t.episodes.len();
    let mut goals: Vec<(f32, f32)> = Vec::new();
    for (k, (ep, pts)) in t.episodes.iter().enumerate() {
        let color = PATH_COLORS[k % PATH_COLORS.len()];
        let path: Vec<(f32, f32)> = pts.iter().map(|p| (p.x, p.y)).collect();
        chart
            .draw_series([PathElement::new(path.clone(), color.stroke_width(2))])
            .map_err(draw_err)?;
        if let Some(&last) = path.last() {
            chart
                .draw_series([Cross::new(last, 6, color.stroke_width(2))])
                .map_err(draw_err)?;
        }
        if k < 8 {
            legend.push((
                Symbol::Line(color),
                format!("episode {ep} ({} steps)", pts.len()),
            ));
        } else if k == 8 {
            legend.push((
                Symbol::Line(RGBColor(150, 150, 150)),
                format!("... {} episodes in all", n),
            ));
        }
        for g in pts.iter().filter_map(|p| p.goal) {
            if !goals.contains(&g) {
                goals.push(g);
            }
        }
    }
    chart
        .draw_series(
            goals
                .iter()
                .map(|&g| TriangleMarker::new(g, 8, TRAJ_GOAL.filled())),
        )
        .map_err(draw_err)?;
    if !goals.is_empty() {
        legend.push((Symbol::Triangle(TRAJ_GOAL), "goal in trajectory".into()));
    }
    legend.push((Symbol::Cross(ROBOT), "last position of an episode".into()));
    Ok(())
}

/// The robot's disc at `pose`, radius `r` (m), with an arrow along its heading.
fn draw_robot<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    pose: Pose,
    r: f32,
) -> Result<(), RenderError> {
    let mut ring = circle_pts((pose.x, pose.y), r, 48);
    ring.push(ring[0]);
    chart
        .draw_series([Polygon::new(ring.clone(), WHITE.mix(0.8).filled())])
        .map_err(draw_err)?;
    chart
        .draw_series([PathElement::new(ring, ROBOT.stroke_width(2))])
        .map_err(draw_err)?;
    let dir = (pose.yaw.cos(), pose.yaw.sin());
    let (shaft, head) = arrow((pose.x, pose.y), dir, r * 1.6);
    chart
        .draw_series([PathElement::new(shaft, ROBOT.stroke_width(2))])
        .map_err(draw_err)?;
    chart
        .draw_series([Polygon::new(head, ROBOT.filled())])
        .map_err(draw_err)?;
    Ok(())
}

fn size_font(area: &DrawingArea<BitMapBackend<'_>, Shift>) -> u32 {
    (area.dim_in_pixel().1 / 55).max(10)
}

fn draw_legend(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    scenario: &Scenario,
    trajectory: Option<&Trajectory>,
    items: &[(Symbol, String)],
    size: u32,
) -> Result<(), RenderError> {
    let fs = (size / 55).max(10) as i32;
    let x = fs / 2;
    let mut y = fs * 2;
    let title = ("sans-serif", fs + 10).into_font().style(FontStyle::Bold);
    area.draw(&Text::new(
        format!("scenario: {}", scenario.name()),
        (x, y),
        title,
    ))
    .map_err(draw_err)?;
    y += fs * 2 + 6;
    let text = ("sans-serif", fs).into_font();
    let width_chars = (area.dim_in_pixel().0 as i32 / (fs * 55 / 100)).max(20) as usize;
    for line in wrap(&scenario.description, width_chars) {
        area.draw(&Text::new(line, (x, y), text.clone()))
            .map_err(draw_err)?;
        y += fs + 6;
    }
    if let Some(t) = trajectory {
        let steps: usize = t.episodes.values().map(Vec::len).sum();
        area.draw(&Text::new(
            format!("trajectory: {} episodes, {steps} points", t.episodes.len()),
            (x, y),
            text.clone(),
        ))
        .map_err(draw_err)?;
        y += fs + 6;
    }
    y += fs;
    area.draw(&Text::new(
        "legend",
        (x, y),
        ("sans-serif", fs + 2).into_font().style(FontStyle::Bold),
    ))
    .map_err(draw_err)?;
    y += fs + 12;
    for (sym, label) in items {
        let (sx, sy) = (x + fs / 2, y + fs / 2);
        match sym {
            Symbol::Fill(c) => area.draw(&Rectangle::new(
                [(sx - fs / 2, sy - fs / 3), (sx + fs / 2, sy + fs / 3)],
                c.filled(),
            )),
            Symbol::Ring(c) => area.draw(&Circle::new((sx, sy), fs / 2, c.stroke_width(2))),
            Symbol::Line(c) => area.draw(&PathElement::new(
                vec![(sx - fs / 2, sy), (sx + fs / 2, sy)],
                c.stroke_width(3),
            )),
            Symbol::Dot(c) => area.draw(&Circle::new((sx, sy), fs / 4, c.filled())),
            Symbol::Cross(c) => area.draw(&Cross::new((sx, sy), fs / 3, c.stroke_width(2))),
            Symbol::Triangle(c) => area.draw(&TriangleMarker::new((sx, sy), fs / 2, c.filled())),
            Symbol::Scale(px) => {
                y += fs / 2;
                draw_scale_bar(area, (sx - fs / 2, y), *px, fs, label, &text)?;
                y += fs + 10;
                continue;
            }
        }
        .map_err(draw_err)?;
        area.draw(&Text::new(label.clone(), (x + fs * 2, y), text.clone()))
            .map_err(draw_err)?;
        y += fs + 10;
    }
    Ok(())
}

/// The legend's scale bar, `px` pixels long from `(x0, y)` (its row's top), with its label.
fn draw_scale_bar(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    (x0, y): (i32, i32),
    px: i32,
    fs: i32,
    label: &str,
    text: &FontDesc<'_>,
) -> Result<(), RenderError> {
    let (sy, x1) = (y + fs / 2, x0 + px);
    area.draw(&PathElement::new(
        vec![(x0, sy), (x1, sy)],
        BLACK.stroke_width(4),
    ))
    .and_then(|_| {
        area.draw(&PathElement::new(
            vec![(x0, sy - fs / 3), (x0, sy + fs / 3)],
            BLACK.stroke_width(2),
        ))
    })
    .and_then(|_| {
        area.draw(&PathElement::new(
            vec![(x1, sy - fs / 3), (x1, sy + fs / 3)],
            BLACK.stroke_width(2),
        ))
    })
    .and_then(|_| {
        area.draw(&Text::new(
            format!("scale: {label}"),
            (x1 + fs / 2, y),
            text.clone(),
        ))
    })
    .map_err(draw_err)
}

fn wrap(s: &str, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut cur = String::new();
    for word in s.split_whitespace() {
        if !cur.is_empty() && cur.len() + 1 + word.len() > width {
            lines.push(std::mem::take(&mut cur));
        }
        if !cur.is_empty() {
            cur.push(' ');
        }
        cur.push_str(word);
    }
    if !cur.is_empty() {
        lines.push(cur);
    }
    lines
}
