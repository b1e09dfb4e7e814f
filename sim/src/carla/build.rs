//! From the planner graph to a town: roads, lanes, connectors, lights and
//! spawn points.

use std::collections::{BTreeMap, BTreeSet};
use std::f64::consts::FRAC_PI_2;

use glam::DVec2;

use super::numbering::{RouteShape, number_spawns};
use super::{ImportError, PlannerGraph, scenery_gen};
use crate::geom::{right_of, sample_arc, yaw_of};
use crate::town::{
    Arm, Junction, Lane, LaneKind, Light, Movement, Road, Scenery, SpawnPoint, Style, Town,
    TownData,
};

/// Choices the importer makes that CARLA's graph does not fix.
#[derive(Clone, Debug)]
pub struct ImportOptions {
    /// Town name.
    pub name: String,
    /// Lane width, metres (CARLA: ≈ 4.0).
    pub lane_width: f64,
    /// Sidewalk width, metres.
    pub sidewalk_width: f64,
    /// Half the side of a junction square, metres.
    pub junction_half_size: f64,
    /// Curb radius at junction corners, metres.
    pub curb_radius: f64,
    /// Centre-line radius of the 90° bends between junctions, metres.
    pub corner_radius: f64,
    /// How many spawn points to place.
    pub spawn_points: usize,
    /// Keep spawn points this far from junction areas, metres.
    pub spawn_margin: f64,
    /// CARLA's traffic-light positions (our frame), if known.
    pub lights: Option<Vec<DVec2>>,
    /// Visual style and scenery ranges.
    pub style: Style,
    /// Seed for scenery placement and spawn numbering.
    pub seed: u64,
    /// Route shapes the spawn numbering must give (CoRL2017's straight and
    /// one-turn pairs).
    pub shapes: Vec<RouteShape>,
}

impl ImportOptions {
    /// Defaults measured on CARLA's lane maps, for a town called `name`.
    pub fn new(name: &str, style: Style) -> Self {
        Self {
            name: name.to_string(),
            lane_width: 4.0,
            sidewalk_width: 3.0,
            junction_half_size: 8.0,
            curb_radius: 4.0,
            corner_radius: 12.0,
            spawn_points: 152,
            spawn_margin: 6.0,
            lights: None,
            style,
            seed: 1,
            shapes: Vec::new(),
        }
    }
}

/// What the importer did that a user should know.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ImportReport {
    /// Lights placed at CARLA's positions.
    pub lights_matched: usize,
    /// Lights placed at the default position (no CARLA light near).
    pub lights_defaulted: usize,
    /// CARLA lights that matched no approach.
    pub lights_unused: Vec<DVec2>,
    /// Distance between consecutive spawn points along lanes, metres.
    pub spawn_spacing: f64,
    /// Route shapes asked for, and how many of them the numbering missed.
    pub shapes: (usize, usize),
}

/// A piece of a road centre line.
#[derive(Clone, Copy, Debug)]
enum Piece {
    Line(DVec2, DVec2),
    /// Arc around `centre`, from angle `start` sweeping `sweep` (+ = left turn).
    Arc {
        centre: DVec2,
        radius: f64,
        start: f64,
        sweep: f64,
    },
}

impl Piece {
    fn reversed(self) -> Self {
        match self {
            Piece::Line(a, b) => Piece::Line(b, a),
            Piece::Arc {
                centre,
                radius,
                start,
                sweep,
            } => Piece::Arc {
                centre,
                radius,
                start: start + sweep,
                sweep: -sweep,
            },
        }
    }

    /// The piece shifted `o` metres to the right of its travel direction.
    fn offset_right(self, o: f64) -> Self {
        match self {
            Piece::Line(a, b) => {
                let n = right_of((b - a).normalize()) * o;
                Piece::Line(a + n, b + n)
            }
            Piece::Arc {
                centre,
                radius,
                start,
                sweep,
            } => Piece::Arc {
                centre,
                radius: radius + o * sweep.signum(),
                start,
                sweep,
            },
        }
    }
}

fn sample(pieces: &[Piece]) -> Vec<DVec2> {
    let mut out: Vec<DVec2> = Vec::new();
    for p in pieces {
        let pts = match *p {
            Piece::Line(a, b) => vec![a, b],
            Piece::Arc {
                centre,
                radius,
                start,
                sweep,
            } => sample_arc(centre, radius, start, sweep),
        };
        for q in pts {
            if out.last().is_none_or(|l| l.distance(q) > 1e-9) {
                out.push(q);
            }
        }
    }
    out
}

/// Shortens the first and last (straight) pieces by `cut` metres.
fn trim(mut pieces: Vec<Piece>, cut: f64) -> Vec<Piece> {
    if let Some(Piece::Line(a, b)) = pieces.first_mut() {
        *a += (*b - *a).normalize() * cut;
    }
    if let Some(Piece::Line(a, b)) = pieces.last_mut() {
        *b -= (*b - *a).normalize() * cut;
    }
    pieces
}

type Node = (i32, i32);

/// Builds a town from a planner graph.
pub fn import(
    graph: &PlannerGraph,
    opts: &ImportOptions,
) -> Result<(Town, ImportReport), ImportError> {
    let gerr = |message: String| ImportError::Graph {
        file: graph.file.clone(),
        message,
    };
    let mut adj: BTreeMap<Node, BTreeSet<Node>> = BTreeMap::new();
    for e in &graph.edges {
        adj.entry(e.from).or_default().insert(e.to);
        adj.entry(e.to).or_default().insert(e.from);
    }
    let pos = |n: Node| graph.position(n);
    let dir = |a: Node, b: Node| (pos(b) - pos(a)).normalize();
    // Junctions: nodes where three or more roads meet, numbered by position.
    let mut junction_nodes: Vec<Node> = Vec::new();
    for (&n, nb) in &adj {
        match nb.len() {
            1 => {
                return Err(gerr(format!(
                    "node {n:?} is a dead end: dead ends are not supported"
                )));
            }
            2 => {
                let v: Vec<&Node> = nb.iter().collect();
                let (a, b) = (dir(n, *v[0]), dir(n, *v[1]));
                if a.dot(b).abs() > 1e-9 && a.dot(b) > -1.0 + 1e-9 {
                    return Err(gerr(format!("node {n:?}: bends must be 90°")));
                }
            }
            _ => junction_nodes.push(n),
        }
    }
    junction_nodes.sort_by(|a, b| {
        let (pa, pb) = (pos(*a), pos(*b));
        pa.x.total_cmp(&pb.x).then(pa.y.total_cmp(&pb.y))
    });
    if junction_nodes.is_empty() {
        return Err(gerr(
            "the graph has no junction (a node with 3 or more edges)".into(),
        ));
    }
    let jid: BTreeMap<Node, usize> = junction_nodes
        .iter()
        .enumerate()
        .map(|(i, n)| (*n, i))
        .collect();
    let by_angle = |n: Node| {
        let mut v: Vec<Node> = adj[&n].iter().copied().collect();
        v.sort_by(|a, b| yaw_of(dir(n, *a)).total_cmp(&yaw_of(dir(n, *b))));
        v
    };

    // Roads: chains of edges from junction to junction.
    let h = opts.junction_half_size;
    let r_c = opts.corner_radius;
    let mut used: BTreeSet<(Node, Node)> = BTreeSet::new();
    let mut chains: Vec<Vec<Node>> = Vec::new();
    for &j in &junction_nodes {
        for first in by_angle(j) {
            if used.contains(&(j, first)) {
                continue;
            }
            let mut chain = vec![j, first];
            while !jid.contains_key(chain.last().unwrap()) {
                let (prev, cur) = (chain[chain.len() - 2], chain[chain.len() - 1]);
                let next = *adj[&cur].iter().find(|&&x| x != prev).unwrap();
                chain.push(next);
            }
            for w in chain.windows(2) {
                used.insert((w[0], w[1]));
                used.insert((w[1], w[0]));
            }
            chains.push(chain);
        }
    }
    let mut unvisited = adj
        .iter()
        .flat_map(|(a, nb)| nb.iter().map(move |b| (*a, *b)))
        .filter(|e| !used.contains(e));
    if let Some((a, _)) = unvisited.next() {
        return Err(gerr(format!(
            "node {a:?} is on a loop without any junction"
        )));
    }

    let mut road_pieces: Vec<Vec<Piece>> = Vec::new();
    for chain in &chains {
        let pts: Vec<DVec2> = chain.iter().map(|n| pos(*n)).collect();
        let is_corner = |i: usize| {
            i > 0
                && i + 1 < pts.len()
                && (pts[i] - pts[i - 1])
                    .normalize()
                    .dot((pts[i + 1] - pts[i]).normalize())
                    .abs()
                    < 0.5
        };
        for i in 0..pts.len() - 1 {
            let need = [i, i + 1]
                .iter()
                .map(|&k| {
                    if k == 0 || k == pts.len() - 1 {
                        h
                    } else if is_corner(k) {
                        r_c
                    } else {
                        0.0
                    }
                })
                .sum::<f64>();
            if pts[i].distance(pts[i + 1]) < need + 1.0 {
                return Err(gerr(format!(
                    "edge {:?} → {:?} is {:.1} m long, too short for its junction areas and bends ({need:.1} m)",
                    chain[i],
                    chain[i + 1],
                    pts[i].distance(pts[i + 1])
                )));
            }
        }
        let mut pieces = Vec::new();
        let mut cursor = pts[0];
        for i in 1..pts.len() - 1 {
            if !is_corner(i) {
                continue;
            }
            let (din, dout) = (
                (pts[i] - pts[i - 1]).normalize(),
                (pts[i + 1] - pts[i]).normalize(),
            );
            let (t0, t1) = (pts[i] - din * r_c, pts[i] + dout * r_c);
            pieces.push(Piece::Line(cursor, t0));
            let left = din.perp_dot(dout) > 0.0;
            let centre = if left {
                t0 + din.perp() * r_c
            } else {
                t0 - din.perp() * r_c
            };
            let sweep = if left { FRAC_PI_2 } else { -FRAC_PI_2 };
            pieces.push(Piece::Arc {
                centre,
                radius: r_c,
                start: yaw_of(t0 - centre),
                sweep,
            });
            cursor = t1;
        }
        pieces.push(Piece::Line(cursor, *pts.last().unwrap()));
        road_pieces.push(pieces);
    }

    // Road lanes: forward = 2r, backward = 2r + 1, cut at the junction squares.
    let half_lane = opts.lane_width / 2.0;
    let mut lanes: Vec<Lane> = Vec::new();
    let mut roads: Vec<Road> = Vec::new();
    for (r, (chain, pieces)) in chains.iter().zip(&road_pieces).enumerate() {
        let fwd: Vec<Piece> = pieces.iter().map(|p| p.offset_right(half_lane)).collect();
        let bwd: Vec<Piece> = pieces
            .iter()
            .rev()
            .map(|p| p.reversed().offset_right(half_lane))
            .collect();
        lanes.push(Lane::new(
            2 * r,
            LaneKind::Road {
                road: r,
                forward: true,
            },
            sample(&trim(fwd, h)),
            vec![],
        ));
        lanes.push(Lane::new(
            2 * r + 1,
            LaneKind::Road {
                road: r,
                forward: false,
            },
            sample(&trim(bwd, h)),
            vec![],
        ));
        roads.push(Road {
            id: r,
            from: jid[&chain[0]],
            to: jid[chain.last().unwrap()],
            centre: sample(pieces),
            forward: 2 * r,
            backward: 2 * r + 1,
        });
    }

    // Junctions, their arms (incoming and outgoing lane per arm) and connectors.
    let mut junctions = Vec::new();
    struct ArmLanes {
        dir: DVec2,
        incoming: usize,
        outgoing: usize,
    }
    let mut arm_lanes: Vec<Vec<ArmLanes>> = Vec::new();
    for (j, &n) in junction_nodes.iter().enumerate() {
        let mut arms = Vec::new();
        let mut al = Vec::new();
        for nb in by_angle(n) {
            let d = dir(n, nb);
            let (r, starts_here) = roads
                .iter()
                .find_map(|road| {
                    let c = &road.centre;
                    if road.from == j && (c[1] - c[0]).normalize().dot(d) > 1.0 - 1e-9 {
                        Some((road.id, true))
                    } else if road.to == j
                        && (c[c.len() - 2] - c[c.len() - 1]).normalize().dot(d) > 1.0 - 1e-9
                    {
                        Some((road.id, false))
                    } else {
                        None
                    }
                })
                .expect("every junction arm starts a road");
            arms.push(Arm { road: r, dir: d });
            let (incoming, outgoing) = if starts_here {
                (2 * r + 1, 2 * r)
            } else {
                (2 * r, 2 * r + 1)
            };
            al.push(ArmLanes {
                dir: d,
                incoming,
                outgoing,
            });
        }
        junctions.push(Junction {
            id: j,
            centre: pos(n),
            half_size: h,
            arms,
        });
        arm_lanes.push(al);
    }
    for (j, al) in arm_lanes.iter().enumerate() {
        for a in al {
            for b in al {
                if std::ptr::eq(a, b) {
                    continue;
                }
                let (din, dout) = (-a.dir, b.dir);
                let cross = din.perp_dot(dout);
                let movement = if cross > 0.1 {
                    Movement::Left
                } else if cross < -0.1 {
                    Movement::Right
                } else if din.dot(dout) > 0.0 {
                    Movement::Straight
                } else {
                    continue;
                };
                let start = *lanes[a.incoming].points.last().unwrap();
                let end = lanes[b.outgoing].points[0];
                let points = if movement == Movement::Straight {
                    vec![start, end]
                } else {
                    // Circle tangent to the incoming direction at `start` and to
                    // the outgoing one at `end`.
                    let (n0, n1) = (din.perp(), dout.perp());
                    let det = n0.perp_dot(-n1);
                    let t = (end - start).perp_dot(-n1) / det;
                    let centre = start + n0 * t;
                    let radius = centre.distance(start);
                    if (centre.distance(end) - radius).abs() > 1e-6 {
                        return Err(gerr(format!(
                            "junction {j}: arms are not perpendicular, no arc fits"
                        )));
                    }
                    sample_arc(centre, radius, yaw_of(start - centre), din.angle_to(dout))
                };
                let id = lanes.len();
                lanes.push(Lane::new(
                    id,
                    LaneKind::Connector {
                        junction: j,
                        movement,
                    },
                    points,
                    vec![b.outgoing],
                ));
                lanes[a.incoming].successors.push(id);
            }
        }
    }

    // Lights: one per approach, at CARLA's position where one is near.
    let mut lights = Vec::new();
    let mut report = ImportReport::default();
    let mut carla = opts.lights.clone().unwrap_or_default();
    for (j, al) in arm_lanes.iter().enumerate() {
        for a in al {
            let din = -a.dir;
            let default =
                junctions[j].centre + a.dir * (h + 5.0) + right_of(din) * (opts.lane_width + 0.6);
            let nearest = carla
                .iter()
                .enumerate()
                .map(|(i, p)| (i, p.distance(default)))
                .filter(|(_, d)| *d < 6.0)
                .min_by(|x, y| x.1.total_cmp(&y.1));
            let pos = match nearest {
                Some((i, _)) => {
                    report.lights_matched += 1;
                    carla.swap_remove(i)
                }
                None => {
                    report.lights_defaulted += 1;
                    default
                }
            };
            lights.push(Light {
                id: lights.len(),
                junction: j,
                approach: a.incoming,
                pos,
                yaw: yaw_of(a.dir),
            });
        }
    }
    report.lights_unused = carla;

    // Spawn points: evenly along the road lanes, away from junction areas.
    let m = opts.spawn_margin;
    let usable: Vec<(usize, f64)> = lanes
        .iter()
        .filter(|l| matches!(l.kind, LaneKind::Road { .. }))
        .map(|l| (l.id, (l.length() - 2.0 * m).max(0.0)))
        .collect();
    let total: f64 = usable.iter().map(|u| u.1).sum();
    if opts.spawn_points == 0 || total <= 0.0 {
        return Err(gerr("no room for spawn points".into()));
    }
    let spacing = total / opts.spawn_points as f64;
    report.spawn_spacing = spacing;
    let mut spawn_points = Vec::new();
    let (mut k, mut acc) = (0usize, 0.0);
    for (lane, len) in usable {
        while k < opts.spawn_points && (k as f64 + 0.5) * spacing < acc + len {
            let s = m + (k as f64 + 0.5) * spacing - acc;
            let line = &lanes[lane].line;
            spawn_points.push(SpawnPoint {
                id: k,
                lane,
                s,
                pos: line.point_at(s),
                yaw: yaw_of(line.direction_at(s)),
            });
            k += 1;
        }
        acc += len;
    }

    let mut data = TownData {
        name: opts.name.clone(),
        source: format!(
            "imported from CARLA 0.8.4 planner graph {} by `sim town import-carla`",
            graph
                .file
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default()
        ),
        lane_width: opts.lane_width,
        sidewalk_width: opts.sidewalk_width,
        curb_radius: opts.curb_radius,
        junctions,
        roads,
        lanes,
        lights,
        spawn_points,
        scenery: Scenery {
            style: opts.style.clone(),
            buildings: vec![],
            trees: vec![],
            poles: vec![],
            fences: vec![],
        },
    };
    round_data(&mut data);
    let bare = Town::from_data(data).map_err(ImportError::Invalid)?;
    let (slot, missed) = number_spawns(&bare, &opts.shapes, opts.seed);
    report.shapes = (opts.shapes.len(), missed);
    let mut data = bare.data().clone();
    let slots = std::mem::take(&mut data.spawn_points);
    data.spawn_points = slot
        .iter()
        .enumerate()
        .map(|(id, &s)| SpawnPoint {
            id,
            ..slots[s].clone()
        })
        .collect();
    let bare = Town::from_data(data).map_err(ImportError::Invalid)?;
    let scenery = scenery_gen::generate(&bare, &opts.style, opts.seed);
    let mut data = bare.data().clone();
    data.scenery = scenery;
    round_data(&mut data);
    let town = Town::from_data(data).map_err(ImportError::Invalid)?;
    Ok((town, report))
}

/// Rounds coordinates to 0.1 mm (angles to µrad) so town files stay
/// readable and diff well; far below anything the simulator can tell.
fn round_data(d: &mut TownData) {
    let r = |x: &mut f64, q: f64| *x = (*x * q).round() / q;
    let rv = |v: &mut DVec2| {
        v.x = (v.x * 1e4).round() / 1e4;
        v.y = (v.y * 1e4).round() / 1e4;
    };
    for j in &mut d.junctions {
        rv(&mut j.centre);
    }
    for road in &mut d.roads {
        road.centre.iter_mut().for_each(rv);
    }
    for l in &mut d.lanes {
        l.points.iter_mut().for_each(rv);
    }
    for l in &mut d.lights {
        rv(&mut l.pos);
        r(&mut l.yaw, 1e6);
    }
    for s in &mut d.spawn_points {
        rv(&mut s.pos);
        r(&mut s.s, 1e4);
        r(&mut s.yaw, 1e6);
    }
    let sc = &mut d.scenery;
    for b in &mut sc.buildings {
        rv(&mut b.centre);
        rv(&mut b.size);
        r(&mut b.yaw, 1e6);
        r(&mut b.height, 1e4);
    }
    for t in &mut sc.trees {
        rv(&mut t.pos);
        r(&mut t.height, 1e4);
        r(&mut t.crown, 1e4);
    }
    for p in &mut sc.poles {
        rv(&mut p.pos);
    }
    for f in &mut sc.fences {
        rv(&mut f.from);
        rv(&mut f.to);
    }
}
