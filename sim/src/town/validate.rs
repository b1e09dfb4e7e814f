//! Everything a town file must satisfy before the simulator trusts it. The
//! first pass checks references and numbers (so later code may index without
//! checks); the second, with the spatial index built, checks geometry.

use glam::DVec2;

use super::{Invalid, LaneKind, Surface, Town, TownData};
use crate::geom::{OrientedBox, wrap_angle};

/// How far apart two points may be and still count as the same, metres.
const JOIN: f64 = 0.05;

/// How far from the origin any point may lie, metres. CARLA's towns span
/// a few hundred metres; a coordinate of 1e308 is finite but makes every
/// length through it infinite and every projection onto it NaN.
pub const EXTENT: f64 = 100_000.0;

/// The largest length, width or height a town may give, metres.
pub const SIZE: f64 = 1_000.0;

fn finite(section: &'static str, id: usize, field: &str, pts: &[DVec2]) -> Result<(), Invalid> {
    match pts
        .iter()
        .position(|p| !(p.is_finite() && p.abs().max_element() <= EXTENT))
    {
        Some(i) => Err(Invalid::at(
            section,
            id,
            field,
            format!("point {i} is not a finite number within {EXTENT} m of the origin"),
        )),
        None => Ok(()),
    }
}

/// A length in (0, SIZE].
fn size(v: f64) -> bool {
    v.is_finite() && v > 0.0 && v <= SIZE
}

fn ids<T>(section: &'static str, items: &[T], id: impl Fn(&T) -> usize) -> Result<(), Invalid> {
    for (i, it) in items.iter().enumerate() {
        if id(it) != i {
            return Err(Invalid::at(
                section,
                id(it),
                "id",
                format!(
                    "ids must count 0, 1, 2, ... in order: item {i} has id {}",
                    id(it)
                ),
            ));
        }
    }
    Ok(())
}

fn positive(field: &str, v: f64) -> Result<(), Invalid> {
    if size(v) {
        Ok(())
    } else {
        Err(Invalid::town(
            field,
            format!("must be a positive number of at most {SIZE} m, found {v}"),
        ))
    }
}

/// References, counts and numbers. Each step below is one section of the
/// town file, checked in this fixed order so that the first error reported
/// is the same as it always was, and so that later steps may index what
/// earlier steps have vouched for.
pub fn structure(t: &TownData) -> Result<(), Invalid> {
    check_widths(t)?;
    check_ids(t)?;
    check_junctions(t)?;
    check_junction_overlaps(t)?;
    check_roads(t)?;
    check_lanes(t)?;
    check_lights(t)?;
    check_spawn_points(t)?;
    check_scenery(t)
}

/// The town-wide widths come first: the junction check measures
/// `half_size` against `lane_width + curb_radius`.
fn check_widths(t: &TownData) -> Result<(), Invalid> {
    positive("lane_width", t.lane_width)?;
    positive("sidewalk_width", t.sidewalk_width)?;
    if !(t.curb_radius.is_finite() && t.curb_radius >= 0.0 && t.curb_radius <= SIZE) {
        return Err(Invalid::town("curb_radius", "must be zero or positive"));
    }
    Ok(())
}

/// Ids must count 0, 1, 2, ... in every list, so that every later check
/// (and the simulator) may use an id as an index into its list.
fn check_ids(t: &TownData) -> Result<(), Invalid> {
    ids("junctions", &t.junctions, |j| j.id)?;
    ids("roads", &t.roads, |r| r.id)?;
    ids("lanes", &t.lanes, |l| l.id)?;
    ids("lights", &t.lights, |l| l.id)?;
    ids("spawn_points", &t.spawn_points, |s| s.id)?;
    Ok(())
}

/// Each junction: a finite centre, room for its curbs, at least 3 arms,
/// and every arm a unit vector naming an existing road that ends here and
/// pointing a different way from the arms before it.
fn check_junctions(t: &TownData) -> Result<(), Invalid> {
    for j in &t.junctions {
        let at = |f: &str, m: String| Invalid::at("junctions", j.id, f, m);
        finite("junctions", j.id, "centre", &[j.centre])?;
        if !(j.half_size.is_finite()
            && j.half_size >= t.lane_width + t.curb_radius
            && j.half_size <= SIZE)
        {
            return Err(at(
                "half_size",
                format!(
                    "must be at least lane_width + curb_radius = {} so the curbs fit inside the junction",
                    t.lane_width + t.curb_radius
                ),
            ));
        }
        if j.arms.len() < 3 {
            return Err(at(
                "arms",
                format!("a junction needs at least 3 arms, found {}", j.arms.len()),
            ));
        }
        for (k, arm) in j.arms.iter().enumerate() {
            let Some(road) = t.roads.get(arm.road) else {
                return Err(at(
                    "arms",
                    format!("arm {k} names road {}, which does not exist", arm.road),
                ));
            };
            if (arm.dir.length() - 1.0).abs() > 1e-6 {
                return Err(at(
                    "arms",
                    format!("arm {k} direction is not a unit vector"),
                ));
            }
            if road.from != j.id && road.to != j.id {
                return Err(at(
                    "arms",
                    format!("arm {k}: road {} does not end at this junction", road.id),
                ));
            }
            for other in &j.arms[..k] {
                if other.dir.dot(arm.dir) > 0.9 {
                    return Err(at(
                        "arms",
                        format!("arm {k} points the same way as another arm"),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// No two junction squares overlap; the later junction of a pair is the
/// one blamed. Kept apart from [`check_junctions`] because it runs only
/// after every junction has passed that check.
fn check_junction_overlaps(t: &TownData) -> Result<(), Invalid> {
    for (i, a) in t.junctions.iter().enumerate() {
        for b in &t.junctions[i + 1..] {
            let gap = a.half_size + b.half_size;
            let d = (a.centre - b.centre).abs();
            if d.x < gap && d.y < gap {
                return Err(Invalid::at(
                    "junctions",
                    b.id,
                    "centre",
                    format!("junction area overlaps junction {}", a.id),
                ));
            }
        }
    }
    Ok(())
}

/// Each road: at least 2 finite points, both ends at the centre of an
/// existing junction that lists an arm for it in its direction, and its
/// forward and backward lanes being this road's lanes.
fn check_roads(t: &TownData) -> Result<(), Invalid> {
    for r in &t.roads {
        let at = |f: &str, m: String| Invalid::at("roads", r.id, f, m);
        if r.centre.len() < 2 {
            return Err(at("centre", "needs at least 2 points".into()));
        }
        finite("roads", r.id, "centre", &r.centre)?;
        for (field, j, end, next) in [
            ("from", r.from, r.centre[0], r.centre[1]),
            (
                "to",
                r.to,
                r.centre[r.centre.len() - 1],
                r.centre[r.centre.len() - 2],
            ),
        ] {
            let Some(jn) = t.junctions.get(j) else {
                return Err(at(field, format!("junction {j} does not exist")));
            };
            if end.distance(jn.centre) > JOIN {
                return Err(at(
                    "centre",
                    format!("must start/end at the centre of junction {j}"),
                ));
            }
            let dir = (next - end).normalize_or_zero();
            if !jn
                .arms
                .iter()
                .any(|a| a.road == r.id && a.dir.dot(dir) > 1.0 - 1e-6)
            {
                return Err(at(
                    field,
                    format!("junction {j} lists no arm for this road in its direction"),
                ));
            }
        }
        for (field, lane, fwd) in [
            ("forward", r.forward, true),
            ("backward", r.backward, false),
        ] {
            match t.lanes.get(lane).map(|l| l.kind) {
                Some(LaneKind::Road { road, forward }) if road == r.id && forward == fwd => {}
                Some(_) => {
                    return Err(at(
                        field,
                        format!("lane {lane} is not this road's {field} lane"),
                    ));
                }
                None => return Err(at(field, format!("lane {lane} does not exist"))),
            }
        }
    }
    Ok(())
}

/// Each lane: at least 2 distinct finite points, a kind naming an existing
/// road or junction, and successors that exist, differ from itself and
/// start where it ends (no dead ends, no dangling links).
fn check_lanes(t: &TownData) -> Result<(), Invalid> {
    for l in &t.lanes {
        let at = |f: &str, m: String| Invalid::at("lanes", l.id, f, m);
        if l.points.len() < 2 || l.length() <= 0.0 {
            return Err(at(
                "points",
                "a lane needs at least 2 distinct points".into(),
            ));
        }
        finite("lanes", l.id, "points", &l.points)?;
        match l.kind {
            LaneKind::Road { road, .. } if road >= t.roads.len() => {
                return Err(at("kind", format!("road {road} does not exist")));
            }
            LaneKind::Connector { junction, .. } if junction >= t.junctions.len() => {
                return Err(at("kind", format!("junction {junction} does not exist")));
            }
            _ => {}
        }
        if l.successors.is_empty() {
            return Err(at(
                "successors",
                "the lane leads nowhere (dead ends are not allowed)".into(),
            ));
        }
        let end = *l.points.last().unwrap();
        for &s in &l.successors {
            let Some(next) = t.lanes.get(s) else {
                return Err(at(
                    "successors",
                    format!("lane {s} does not exist (dangling lane link)"),
                ));
            };
            if s == l.id {
                return Err(at(
                    "successors",
                    "a lane cannot continue into itself".into(),
                ));
            }
            if next.points.first().is_none_or(|p| p.distance(end) > JOIN) {
                return Err(at(
                    "successors",
                    format!(
                        "lane {s} does not start where this lane ends ({:.2}, {:.2})",
                        end.x, end.y
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Each traffic light: a finite position, an existing junction, and an
/// approach that is a road lane ending at that junction with no other
/// light before it in the list.
fn check_lights(t: &TownData) -> Result<(), Invalid> {
    for light in &t.lights {
        let at = |f: &str, m: String| Invalid::at("lights", light.id, f, m);
        finite("lights", light.id, "pos", &[light.pos])?;
        if light.junction >= t.junctions.len() {
            return Err(at(
                "junction",
                format!("junction {} does not exist", light.junction),
            ));
        }
        let Some(lane) = t.lanes.get(light.approach) else {
            return Err(at(
                "approach",
                format!("lane {} does not exist", light.approach),
            ));
        };
        let ends_here = lane
            .successors
            .iter()
            .all(|&s| t.lanes[s].junction() == Some(light.junction));
        if !matches!(lane.kind, LaneKind::Road { .. }) || !ends_here {
            return Err(at(
                "approach",
                format!(
                    "lane {} is not a road lane ending at junction {}",
                    light.approach, light.junction
                ),
            ));
        }
        if t.lights[..light.id]
            .iter()
            .any(|o| o.approach == light.approach)
        {
            return Err(at(
                "approach",
                format!("lane {} already has a light", light.approach),
            ));
        }
    }
    Ok(())
}

/// Each spawn point: a finite position on an existing lane, at an `s`
/// within it, within 0.25 m of the lane there and heading along it.
fn check_spawn_points(t: &TownData) -> Result<(), Invalid> {
    for sp in &t.spawn_points {
        let at = |f: &str, m: String| Invalid::at("spawn_points", sp.id, f, m);
        finite("spawn_points", sp.id, "pos", &[sp.pos])?;
        let Some(lane) = t.lanes.get(sp.lane) else {
            return Err(at("lane", format!("lane {} does not exist", sp.lane)));
        };
        if !(0.0..=lane.length()).contains(&sp.s) {
            return Err(at(
                "s",
                format!(
                    "{} is outside lane {} (length {:.2} m)",
                    sp.s,
                    sp.lane,
                    lane.length()
                ),
            ));
        }
        let on = lane.line.point_at(sp.s);
        if on.distance(sp.pos) > 0.25 {
            return Err(at(
                "pos",
                format!(
                    "spawn point is off its lane: {:.2} m from lane {} at s = {:.2}",
                    on.distance(sp.pos),
                    sp.lane,
                    sp.s
                ),
            ));
        }
        let dir = lane.line.direction_at(sp.s);
        if wrap_angle(sp.yaw - dir.y.atan2(dir.x)).abs() > 0.05 {
            return Err(at(
                "yaw",
                format!("heading does not follow lane {}", sp.lane),
            ));
        }
    }
    Ok(())
}

/// The scenery: every palette of the style non-empty (the items index
/// into them), then buildings, trees, poles and fences in that order, each
/// finite, of sane size and with colour indices inside the palette.
fn check_scenery(t: &TownData) -> Result<(), Invalid> {
    let sc = &t.scenery;
    let style = &sc.style;
    for (field, list) in [
        ("facades", &style.facades),
        ("roofs", &style.roofs),
        ("foliage", &style.foliage),
    ] {
        if list.is_empty() {
            return Err(Invalid::town(
                &format!("scenery.style.{field}"),
                "needs at least one colour",
            ));
        }
    }
    for (i, b) in sc.buildings.iter().enumerate() {
        finite("scenery.buildings", i, "centre", &[b.centre])?;
        if !(size(b.size.x) && size(b.size.y) && size(b.height) && b.yaw.is_finite()) {
            return Err(Invalid::town(
                &format!("scenery.buildings[{i}]"),
                format!("needs a finite yaw and size and height in (0, {SIZE}] m"),
            ));
        }
        if b.facade as usize >= style.facades.len() || b.roof as usize >= style.roofs.len() {
            return Err(Invalid::town(
                &format!("scenery.buildings[{i}]"),
                "colour index beyond the style's palette",
            ));
        }
    }
    for (i, tr) in sc.trees.iter().enumerate() {
        finite("scenery.trees", i, "pos", &[tr.pos])?;
        if !(size(tr.height) && size(tr.crown)) {
            return Err(Invalid::town(
                &format!("scenery.trees[{i}]"),
                format!("needs height and crown in (0, {SIZE}] m"),
            ));
        }
        if tr.foliage as usize >= style.foliage.len() {
            return Err(Invalid::town(
                &format!("scenery.trees[{i}].foliage"),
                "index beyond the style's palette",
            ));
        }
    }
    for (i, p) in sc.poles.iter().enumerate() {
        finite("scenery.poles", i, "pos", &[p.pos])?;
        if !size(p.height) {
            return Err(Invalid::town(
                &format!("scenery.poles[{i}].height"),
                format!("must be in (0, {SIZE}] m, found {}", p.height),
            ));
        }
    }
    for (i, f) in sc.fences.iter().enumerate() {
        finite("scenery.fences", i, "ends", &[f.from, f.to])?;
        if !size(f.height) {
            return Err(Invalid::town(
                &format!("scenery.fences[{i}].height"),
                format!("must be in (0, {SIZE}] m, found {}", f.height),
            ));
        }
    }
    Ok(())
}

/// Geometry that needs the spatial index: lanes lie on their own surface,
/// spawn points stand on road lanes, scenery stays off the road.
pub fn geometry(town: &Town) -> Result<(), Invalid> {
    let t = &town.data;
    for l in &t.lanes {
        if let LaneKind::Road { .. } = l.kind {
            let mid = l.line.point_at(l.length() / 2.0);
            match town.surface_at(mid) {
                Surface::Lane { lane, .. } if lane == l.id => {}
                other => {
                    return Err(Invalid::at(
                        "lanes",
                        l.id,
                        "points",
                        format!("the lane's middle lies on {other:?}, not on its own road lane"),
                    ));
                }
            }
        }
    }
    for sp in &t.spawn_points {
        if !matches!(town.surface_at(sp.pos), Surface::Lane { .. }) {
            return Err(Invalid::at(
                "spawn_points",
                sp.id,
                "pos",
                "spawn point is not on a road lane",
            ));
        }
    }
    for (i, b) in t.scenery.buildings.iter().enumerate() {
        let fp = OrientedBox {
            centre: b.centre,
            yaw: b.yaw,
            half_extents: b.size / 2.0,
        };
        let corners = fp.corners();
        if let Some(p) = fp
            .samples(1.0)
            .chain(corners)
            .find(|p| town.surface_at(*p) != Surface::Offroad)
        {
            return Err(Invalid::town(
                &format!("scenery.buildings[{i}]"),
                format!("overlaps the road or sidewalk at ({:.1}, {:.1})", p.x, p.y),
            ));
        }
    }
    for (i, p) in t.scenery.poles.iter().enumerate() {
        if town.surface_at(p.pos).is_road() {
            return Err(Invalid::town(
                &format!("scenery.poles[{i}]"),
                "stands on the road",
            ));
        }
    }
    for (i, tr) in t.scenery.trees.iter().enumerate() {
        if town.surface_at(tr.pos).is_road() {
            return Err(Invalid::town(
                &format!("scenery.trees[{i}]"),
                "stands on the road",
            ));
        }
    }
    for (i, f) in t.scenery.fences.iter().enumerate() {
        let steps = (f.from.distance(f.to).ceil() as usize).max(1);
        if (0..=steps).any(|k| {
            town.surface_at(f.from.lerp(f.to, k as f64 / steps as f64))
                .is_road()
        }) {
            return Err(Invalid::town(
                &format!("scenery.fences[{i}]"),
                "crosses the road",
            ));
        }
    }
    Ok(())
}
