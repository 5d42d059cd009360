//! Bad scenario files: each malformed field gives its own error, naming the field and the line.

use sim_host::{Scenario, ScenarioError, load_scenario};

const STATIC: &str = include_str!("../scenarios/static.toml");
const COMPLEX: &str = include_str!("../scenarios/complex.toml");

/// Replaces the `nth` (0-based) occurrence of `from` in `text` by `to`, and returns the new text
/// and the 1-based line where the replacement starts.
fn edit(text: &str, from: &str, to: &str, nth: usize) -> (String, usize) {
    let at = text
        .match_indices(from)
        .nth(nth)
        .unwrap_or_else(|| panic!("`{from}` not in text"))
        .0;
    let new = format!("{}{}{}", &text[..at], to, &text[at + from.len()..]);
    let line = text[..at].matches('\n').count() + 1;
    (new, line)
}

/// Parses, expects an error, checks its field and line, and returns its message.
fn expect_err(text: &str, field: &str, line: usize) -> String {
    let err = Scenario::from_toml_str(text, "bad.toml").expect_err("the file is malformed");
    let msg = err.to_string();
    assert_eq!(err.field(), Some(field), "field of: {msg}");
    assert_eq!(err.line(), Some(line), "line of: {msg}");
    assert!(msg.starts_with(&format!("bad.toml:{line}:")), "{msg}");
    assert!(msg.contains(field), "{msg}");
    msg
}

#[test]
fn unknown_field() {
    let (t, line) = edit(STATIC, "radius = 0.15", "radius = 0.15\nradiuss = 0.1", 1);
    let msg = expect_err(&t, "radiuss", line + 1);
    assert!(msg.contains("unknown field"), "{msg}");
}

#[test]
fn unknown_top_level_table() {
    let t = format!("{STATIC}\n[physics]\ngravity = 9.81\n");
    let line = STATIC.lines().count() + 2;
    expect_err(&t, "physics", line);
}

#[test]
fn wrong_type() {
    let (t, line) = edit(STATIC, "radius = 0.15", "radius = \"big\"", 2);
    let msg = expect_err(&t, "radius", line);
    assert!(msg.contains("invalid type"), "{msg}");
}

#[test]
fn wrong_type_inside_an_inline_table() {
    let dynamic = include_str!("../scenarios/dynamic.toml");
    let (t, line) = edit(
        dynamic,
        "angular_speed = 0.35",
        "angular_speed = \"fast\"",
        0,
    );
    expect_err(&t, "angular_speed", line);
}

#[test]
fn negative_radius() {
    let (t, line) = edit(STATIC, "radius = 0.15", "radius = -0.15", 3);
    let msg = expect_err(&t, "obstacles[3].radius", line);
    assert!(msg.contains("must be > 0"), "{msg}");
}

#[test]
fn zero_wall_thickness() {
    let (t, line) = edit(STATIC, "size = [4.0, 0.15]", "size = [4.0, 0.0]", 2);
    expect_err(&t, "walls[2].size", line);
}

#[test]
fn goal_lists_of_unequal_length() {
    let (t, line) = edit(COMPLEX, "y = [0.0, ", "y = [", 0);
    let msg = expect_err(&t, "goals.y", line);
    assert!(msg.contains("has 12 values but goals.x has 13"), "{msg}");
}

#[test]
fn goal_first_index_out_of_range() {
    let (t, line) = edit(COMPLEX, "first_index = 0", "first_index = 13", 0);
    expect_err(&t, "goals.first_index", line);
}

#[test]
fn goal_field_of_the_other_kind() {
    let (t, line) = edit(
        COMPLEX,
        "first_index = 0",
        "first_index = 0\nclearance = 0.4",
        0,
    );
    let msg = expect_err(&t, "goals.clearance", line + 1);
    assert!(msg.contains("not a field of goal kind `list`"), "{msg}");
}

#[test]
fn grid_that_rejects_every_point() {
    let (t, line) = edit(STATIC, "clearance = 0.4", "clearance = 5.0", 0);
    let grid_line = STATIC
        .lines()
        .position(|l| l.starts_with("grid = "))
        .unwrap()
        + 1;
    assert!(grid_line < line);
    expect_err(&t, "goals.grid", grid_line);
}

#[test]
fn negative_clearance() {
    let (t, line) = edit(
        STATIC,
        "previous_clearance = 1.0",
        "previous_clearance = -1.0",
        0,
    );
    expect_err(&t, "goals.previous_clearance", line);
}

#[test]
fn unknown_motion_kind() {
    let (t, line) = edit(COMPLEX, "kind = \"random_walk\"", "kind = \"teleport\"", 1);
    let msg = expect_err(&t, "kind", line);
    assert!(msg.contains("teleport"), "{msg}");
}

#[test]
fn motion_field_of_the_other_kind() {
    let (t, line) = edit(
        COMPLEX,
        "speed = 0.1,",
        "speed = 0.1, angular_speed = 1.0,",
        0,
    );
    let msg = expect_err(&t, "obstacles[0].motion.angular_speed", line);
    assert!(
        msg.contains("not a field of motion kind `random_walk`"),
        "{msg}"
    );
}

#[test]
fn motion_missing_a_field() {
    let (t, line) = edit(COMPLEX, "speed = 0.1, ", "", 1);
    expect_err(&t, "obstacles[1].motion.speed", line);
}

#[test]
fn turn_interval_backwards() {
    let (t, line) = edit(
        COMPLEX,
        "turn_interval = [2.0, 6.0]",
        "turn_interval = [6.0, 2.0]",
        0,
    );
    expect_err(&t, "obstacles[0].motion.turn_interval", line);
}

#[test]
fn negative_speed() {
    let (t, line) = edit(COMPLEX, "speed = 0.1", "speed = -0.1", 0);
    expect_err(&t, "obstacles[0].motion.speed", line);
}

#[test]
fn missing_required_field() {
    let (t, _) = edit(STATIC, "radius = 0.15\n", "", 0);
    let err = Scenario::from_toml_str(&t, "bad.toml").unwrap_err();
    assert_eq!(err.field(), Some("radius"), "{err}");
    assert!(err.to_string().contains("missing field"), "{err}");
    // toml points at the table that lacks it: the first [[obstacles]].
    let table_line = t.lines().position(|l| l == "[[obstacles]]").unwrap() + 1;
    assert!(err.line().unwrap() >= table_line, "{err}");
}

#[test]
fn toml_syntax_error() {
    let (t, line) = edit(STATIC, "radius = 0.15", "radius = ", 0);
    let err = Scenario::from_toml_str(&t, "bad.toml").unwrap_err();
    assert!(matches!(err, ScenarioError::Syntax { .. }), "{err}");
    assert_eq!(err.line(), Some(line), "{err}");
}

#[test]
fn empty_name() {
    let (t, line) = edit(STATIC, "name = \"static\"", "name = \"  \"", 0);
    expect_err(&t, "name", line);
}

#[test]
fn load_scenario_tells_names_from_paths() {
    assert_eq!(load_scenario("dynamic").unwrap().name(), "dynamic");
    assert!(matches!(
        load_scenario("dinamic"),
        Err(ScenarioError::UnknownBuiltin { .. })
    ));
    assert!(matches!(
        load_scenario("/no/such/file.toml"),
        Err(ScenarioError::Io { .. })
    ));
    let dir = std::env::temp_dir().join(format!("sim-host-scn-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("mine.toml");
    std::fs::write(
        &path,
        STATIC.replace("name = \"static\"", "name = \"mine\""),
    )
    .unwrap();
    assert_eq!(
        load_scenario(path.to_str().unwrap()).unwrap().name(),
        "mine"
    );
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, STATIC.replace("radius = 0.15", "radius = -1.0")).unwrap();
    let err = load_scenario(bad.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with(&bad.display().to_string()),
        "the error names the file: {err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
