//! Broken town files fail with the file, the line and the field.

mod common;

use sim::town::Town;

fn load_err(src: &str) -> String {
    match Town::from_ron(src, "broken.ron") {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted a broken town"),
    }
}

fn good() -> String {
    common::ladder(10).to_ron()
}

/// Line (1-based) of the first line containing `needle` after line `after`.
fn line_of(src: &str, needle: &str, after: usize) -> usize {
    src.lines()
        .enumerate()
        .skip(after)
        .find(|(_, l)| l.contains(needle))
        .unwrap()
        .0
        + 1
}

#[test]
fn the_written_town_loads_back_identically() {
    let src = good();
    let t = Town::from_ron(&src, "ladder.ron").unwrap();
    assert_eq!(t.to_ron(), src);
}

#[test]
fn unknown_field_is_named_with_its_line() {
    let src = good().replacen("  lane_width:", "  lane_widht: 4.0,\n  lane_width:", 1);
    let e = load_err(&src);
    let line = line_of(&src, "lane_widht", 0);
    assert!(e.starts_with(&format!("broken.ron:{line}:")), "{e}");
    assert!(e.contains("lane_widht"), "{e}");
}

#[test]
fn syntax_error_names_its_line() {
    let src = good().replacen("curb_radius: 4.0,", "curb_radius: 4.0.0,", 1);
    let e = load_err(&src);
    assert!(
        e.starts_with(&format!("broken.ron:{}:", line_of(&src, "curb_radius", 0))),
        "{e}"
    );
}

#[test]
fn dangling_lane_link() {
    let src = good();
    let lanes = line_of(&src, "lanes: [", 0);
    let succ = line_of(&src, "successors: [", lanes);
    let mut lines: Vec<String> = src.lines().map(String::from).collect();
    lines[succ - 1] = "      successors: [999],".into();
    let e = load_err(&(lines.join("\n") + "\n"));
    assert!(
        e.contains(&format!(
            "broken.ron:{succ}: lanes[0].successors: lane 999 does not exist (dangling lane link)"
        )),
        "{e}"
    );
}

#[test]
fn overlapping_junctions() {
    let t = common::ladder(10);
    let mut data = t.data().clone();
    data.junctions[1].centre = data.junctions[0].centre + glam::DVec2::new(10.0, 0.0);
    let e = Town::from_data(data).unwrap_err();
    assert_eq!(
        (e.section, e.id, e.field.as_str()),
        ("junctions", Some(1), "centre")
    );
    assert!(e.message.contains("overlaps junction 0"), "{}", e.message);
}

#[test]
fn spawn_point_off_its_lane() {
    let t = common::ladder(10);
    let mut data = t.data().clone();
    data.spawn_points[3].pos.x += 3.0;
    let src = sim::town::data_to_ron(&data);
    let e = load_err(&src);
    assert!(
        e.contains("spawn_points[3].pos: spawn point is off its lane"),
        "{e}"
    );
    let sp = line_of(&src, "spawn_points: [", 0);
    let id = line_of(&src, "id: 3,", sp);
    assert!(e.starts_with(&format!("broken.ron:{}:", id + 3)), "{e}");
}

#[test]
fn building_on_the_road() {
    let t = common::ladder(10);
    let mut data = t.data().clone();
    data.scenery.buildings[0].centre = t.spawn_points()[0].pos;
    let e = load_err(&sim::town::data_to_ron(&data));
    assert!(
        e.contains("scenery.buildings[0]: overlaps the road or sidewalk"),
        "{e}"
    );
}

#[test]
fn light_on_a_lane_that_does_not_reach_its_junction() {
    let t = common::ladder(10);
    let mut data = t.data().clone();
    let other = data
        .lights
        .iter()
        .find(|l| l.junction != data.lights[0].junction)
        .unwrap()
        .approach;
    data.lights[0].approach = other;
    let e = Town::from_data(data).unwrap_err();
    assert_eq!(
        (e.section, e.id, e.field.as_str()),
        ("lights", Some(0), "approach")
    );
}

#[test]
fn lane_that_does_not_join_its_successor() {
    let t = common::ladder(10);
    let mut data = t.data().clone();
    data.lanes[0].points.last_mut().unwrap().y += 1.0;
    let e = Town::from_data(data).unwrap_err();
    assert_eq!(
        (e.section, e.id, e.field.as_str()),
        ("lanes", Some(0), "successors")
    );
    assert!(e.message.contains("does not start where this lane ends"));
}

#[test]
fn missing_file_and_bad_numbers() {
    let e = Town::load("no/such/town.ron").unwrap_err().to_string();
    assert!(e.starts_with("no/such/town.ron: cannot read"), "{e}");
    let src = good().replacen("lane_width: 4.0", "lane_width: -4.0", 1);
    let e = load_err(&src);
    assert!(
        e.contains(&format!(
            "broken.ron:{}: lane_width: must be a positive number",
            line_of(&src, "lane_width", 0)
        )),
        "{e}"
    );
}

/// Found by the loader fuzz test (`sim/tests/fuzz.rs`, `towns`): a point
/// of `1e308` is finite, passed validation, and the spatial index's
/// projection onto the infinitely long segment panicked in `clamp(0, NaN)`.
#[test]
fn a_road_point_of_1e308_is_refused_not_a_panic() {
    let src = std::fs::read_to_string(sim::assets::town_path("Town01")).unwrap();
    let at = src.find("centre: [(").unwrap() + "centre: [(".len();
    let end = at + src[at..].find(',').unwrap();
    let bad = format!("{}1e308{}", &src[..at], &src[end..]);
    let e = match Town::from_ron(&bad, "Town01.ron") {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted a point at 1e308"),
    };
    assert!(
        e.starts_with("Town01.ron") && e.contains("within 100000 m of the origin"),
        "{e}"
    );
}
