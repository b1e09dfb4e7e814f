//! The importer's phases, as steps of a [`Builder`]: junctions, roads,
//! road lanes, junction arms, connectors, lights and spawn points, each
//! reading what the earlier steps left in the builder.

use std::collections::{BTreeMap, BTreeSet};
use std::f64::consts::FRAC_PI_2;

use glam::DVec2;

use super::{ImportError, ImportOptions, ImportReport, PlannerGraph};
use crate::geom::{right_of, sample_arc, yaw_of};
use crate::town::{
    Arm, Junction, Lane, LaneKind, Light, Movement, Road, Scenery, SpawnPoint, TownData,
};

/// A planner-graph node: CARLA's grid coordinates, the key the graph is
/// written in.
type Node = (i32, i32);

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
    /// The same piece travelled the other way: a road's backward lane runs
    /// its centre line in reverse.
    fn reversed(mut self) -> Self {
        match &mut self {
            Piece::Line(a, b) => std::mem::swap(a, b),
            Piece::Arc { start, sweep, .. } => {
                *start += *sweep;
                *sweep = -*sweep;
            }
        }
        self
    }

    /// The piece shifted `o` metres to the right of its travel direction.
    fn offset_right(mut self, o: f64) -> Self {
        match &mut self {
            Piece::Line(a, b) => {
                let n = right_of((*b - *a).normalize()) * o;
                *a += n;
                *b += n;
            }
            Piece::Arc { radius, sweep, .. } => *radius += o * sweep.signum(),
        }
        self
    }
}

/// The pieces as one polyline, without repeating the points where they
/// join: towns store lines, not pieces.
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

/// Whether the road's point `i` is a 90° bend (not an end, not straight
/// through): bends need room for their arc and get one.
fn is_corner(pts: &[DVec2], i: usize) -> bool {
    i > 0
        && i + 1 < pts.len()
        && (pts[i] - pts[i - 1])
            .normalize()
            .dot((pts[i + 1] - pts[i]).normalize())
            .abs()
            < 0.5
}

/// A road's centre line through the points `pts`: straight runs joined by
/// arcs of radius `r_c` at its bends, so cars never turn on the spot.
fn bend_pieces(pts: &[DVec2], r_c: f64) -> Vec<Piece> {
    let mut pieces = Vec::new();
    let mut cursor = pts[0];
    for i in 1..pts.len() - 1 {
        if !is_corner(pts, i) {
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
    pieces
}

/// The arc of a turning connector: the circle tangent to the incoming
/// direction `din` at `start` and to the outgoing one `dout` at `end`.
/// `None` when no circle touches both (the arms are not perpendicular).
fn turn_arc(start: DVec2, end: DVec2, din: DVec2, dout: DVec2) -> Option<Vec<DVec2>> {
    let (n0, n1) = (din.perp(), dout.perp());
    let det = n0.perp_dot(-n1);
    let t = (end - start).perp_dot(-n1) / det;
    let centre = start + n0 * t;
    let radius = centre.distance(start);
    if (centre.distance(end) - radius).abs() > 1e-6 {
        return None;
    }
    Some(sample_arc(
        centre,
        radius,
        yaw_of(start - centre),
        din.angle_to(dout),
    ))
}

/// One arm of a junction as the connectors and lights see it: its
/// direction out of the junction and the lanes that enter and leave by it.
struct ArmLanes {
    dir: DVec2,
    incoming: usize,
    outgoing: usize,
}

/// The town as it is being built: the graph and options it comes from and
/// what each phase has produced so far. The phases must run in the order
/// [`super::import`] calls them; each one fills the fields the next reads.
pub(super) struct Builder<'a> {
    /// The planner graph being imported.
    graph: &'a PlannerGraph,
    /// The importer's choices.
    opts: &'a ImportOptions,
    /// Each node's neighbours, in node order (the graph is undirected).
    adj: BTreeMap<Node, BTreeSet<Node>>,
    /// Nodes where three or more roads meet, in junction-id order.
    junction_nodes: Vec<Node>,
    /// Junction id of each junction node.
    jid: BTreeMap<Node, usize>,
    /// Each road's nodes, junction to junction; the index is the road id.
    chains: Vec<Vec<Node>>,
    /// Each road's centre line, as pieces.
    road_pieces: Vec<Vec<Piece>>,
    /// Road lanes, then connectors; the index is the lane id.
    lanes: Vec<Lane>,
    /// The roads.
    roads: Vec<Road>,
    /// The junctions with their arms.
    junctions: Vec<Junction>,
    /// Each junction's arms, in the order of `junctions[j].arms`.
    arm_lanes: Vec<Vec<ArmLanes>>,
    /// One light per junction approach.
    lights: Vec<Light>,
    /// Spawn points, numbered along the lanes (renumbered later).
    spawn_points: Vec<SpawnPoint>,
    /// What the user should know, filled in as the phases go.
    report: ImportReport,
}

impl<'a> Builder<'a> {
    /// A builder holding the graph's adjacency, which every phase walks;
    /// nothing is built yet.
    pub(super) fn new(graph: &'a PlannerGraph, opts: &'a ImportOptions) -> Self {
        let mut adj: BTreeMap<Node, BTreeSet<Node>> = BTreeMap::new();
        for e in &graph.edges {
            adj.entry(e.from).or_default().insert(e.to);
            adj.entry(e.to).or_default().insert(e.from);
        }
        Self {
            graph,
            opts,
            adj,
            junction_nodes: Vec::new(),
            jid: BTreeMap::new(),
            chains: Vec::new(),
            road_pieces: Vec::new(),
            lanes: Vec::new(),
            roads: Vec::new(),
            junctions: Vec::new(),
            arm_lanes: Vec::new(),
            lights: Vec::new(),
            spawn_points: Vec::new(),
            report: ImportReport::default(),
        }
    }

    /// The error for a graph that cannot become a town, naming its file.
    fn graph_error(&self, message: String) -> ImportError {
        ImportError::Graph {
            file: self.graph.file.clone(),
            message,
        }
    }

    /// Where node `n` is, in our frame.
    fn pos(&self, n: Node) -> DVec2 {
        self.graph.position(n)
    }

    /// The unit direction from node `a` to node `b`.
    fn dir(&self, a: Node, b: Node) -> DVec2 {
        (self.pos(b) - self.pos(a)).normalize()
    }

    /// Node `n`'s neighbours sorted by the direction they lie in, so roads
    /// and arms are numbered the same way round at every junction.
    fn by_angle(&self, n: Node) -> Vec<Node> {
        let mut v: Vec<Node> = self.adj[&n].iter().copied().collect();
        v.sort_by(|a, b| yaw_of(self.dir(n, *a)).total_cmp(&yaw_of(self.dir(n, *b))));
        v
    }

    /// Junctions: nodes where three or more roads meet, numbered by
    /// position. Also rejects what the later phases cannot build: dead ends
    /// and bends other than 90°.
    pub(super) fn find_junctions(&mut self) -> Result<(), ImportError> {
        let mut junction_nodes: Vec<Node> = Vec::new();
        for (&n, nb) in &self.adj {
            match nb.len() {
                1 => {
                    return Err(self.graph_error(format!(
                        "node {n:?} is a dead end: dead ends are not supported"
                    )));
                }
                2 => {
                    let v: Vec<&Node> = nb.iter().collect();
                    let (a, b) = (self.dir(n, *v[0]), self.dir(n, *v[1]));
                    if a.dot(b).abs() > 1e-9 && a.dot(b) > -1.0 + 1e-9 {
                        return Err(self.graph_error(format!("node {n:?}: bends must be 90°")));
                    }
                }
                _ => junction_nodes.push(n),
            }
        }
        junction_nodes.sort_by(|a, b| {
            let (pa, pb) = (self.pos(*a), self.pos(*b));
            pa.x.total_cmp(&pb.x).then(pa.y.total_cmp(&pb.y))
        });
        if junction_nodes.is_empty() {
            return Err(
                self.graph_error("the graph has no junction (a node with 3 or more edges)".into())
            );
        }
        self.jid = junction_nodes
            .iter()
            .enumerate()
            .map(|(i, n)| (*n, i))
            .collect();
        self.junction_nodes = junction_nodes;
        Ok(())
    }

    /// Roads: chains of edges from junction to junction, found from each
    /// junction in angle order (which fixes the road ids). An edge left
    /// over lies on a loop with no junction, which cannot be a road.
    pub(super) fn trace_roads(&mut self) -> Result<(), ImportError> {
        let mut used: BTreeSet<(Node, Node)> = BTreeSet::new();
        let mut chains: Vec<Vec<Node>> = Vec::new();
        for &j in &self.junction_nodes {
            for first in self.by_angle(j) {
                if used.contains(&(j, first)) {
                    continue;
                }
                let mut chain = vec![j, first];
                while !self.jid.contains_key(chain.last().unwrap()) {
                    let (prev, cur) = (chain[chain.len() - 2], chain[chain.len() - 1]);
                    let next = *self.adj[&cur].iter().find(|&&x| x != prev).unwrap();
                    chain.push(next);
                }
                for w in chain.windows(2) {
                    used.insert((w[0], w[1]));
                    used.insert((w[1], w[0]));
                }
                chains.push(chain);
            }
        }
        let mut unvisited = self
            .adj
            .iter()
            .flat_map(|(a, nb)| nb.iter().map(move |b| (*a, *b)))
            .filter(|e| !used.contains(e));
        if let Some((a, _)) = unvisited.next() {
            return Err(self.graph_error(format!("node {a:?} is on a loop without any junction")));
        }
        self.chains = chains;
        Ok(())
    }

    /// Each road's centre line as pieces: straight runs with arc bends,
    /// after checking every edge has room for them.
    pub(super) fn shape_roads(&mut self) -> Result<(), ImportError> {
        let r_c = self.opts.corner_radius;
        let mut road_pieces: Vec<Vec<Piece>> = Vec::new();
        for chain in &self.chains {
            let pts: Vec<DVec2> = chain.iter().map(|n| self.pos(*n)).collect();
            self.check_edge_lengths(chain, &pts)?;
            road_pieces.push(bend_pieces(&pts, r_c));
        }
        self.road_pieces = road_pieces;
        Ok(())
    }

    /// Fails if an edge of `chain` (at `pts`) is too short for the junction
    /// areas at its ends and the arcs at its bends: the pieces would
    /// overlap and the lanes double back.
    fn check_edge_lengths(&self, chain: &[Node], pts: &[DVec2]) -> Result<(), ImportError> {
        let h = self.opts.junction_half_size;
        let r_c = self.opts.corner_radius;
        for i in 0..pts.len() - 1 {
            let need = [i, i + 1]
                .iter()
                .map(|&k| {
                    if k == 0 || k == pts.len() - 1 {
                        h
                    } else if is_corner(pts, k) {
                        r_c
                    } else {
                        0.0
                    }
                })
                .sum::<f64>();
            if pts[i].distance(pts[i + 1]) < need + 1.0 {
                return Err(self.graph_error(format!(
                    "edge {:?} → {:?} is {:.1} m long, too short for its junction areas and bends ({need:.1} m)",
                    chain[i],
                    chain[i + 1],
                    pts[i].distance(pts[i + 1])
                )));
            }
        }
        Ok(())
    }

    /// Road lanes: forward = 2r, backward = 2r + 1, cut at the junction
    /// squares; and the roads themselves.
    pub(super) fn road_lanes(&mut self) {
        let h = self.opts.junction_half_size;
        let half_lane = self.opts.lane_width / 2.0;
        let mut lanes: Vec<Lane> = Vec::new();
        let mut roads: Vec<Road> = Vec::new();
        for (r, (chain, pieces)) in self.chains.iter().zip(&self.road_pieces).enumerate() {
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
                from: self.jid[&chain[0]],
                to: self.jid[chain.last().unwrap()],
                centre: sample(pieces),
                forward: 2 * r,
                backward: 2 * r + 1,
            });
        }
        self.lanes = lanes;
        self.roads = roads;
    }

    /// Junctions and their arms (incoming and outgoing lane per arm), arms
    /// in angle order.
    pub(super) fn junction_arms(&mut self) {
        let h = self.opts.junction_half_size;
        let mut junctions = Vec::new();
        let mut arm_lanes: Vec<Vec<ArmLanes>> = Vec::new();
        for (j, &n) in self.junction_nodes.iter().enumerate() {
            let mut arms = Vec::new();
            let mut al = Vec::new();
            for nb in self.by_angle(n) {
                let d = self.dir(n, nb);
                let (r, starts_here) = self.arm_road(j, d);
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
                centre: self.pos(n),
                half_size: h,
                arms,
            });
            arm_lanes.push(al);
        }
        self.junctions = junctions;
        self.arm_lanes = arm_lanes;
    }

    /// The road leaving junction `j` in direction `d`, and whether it
    /// starts there (rather than ends): that decides which of its lanes
    /// comes in by the arm.
    fn arm_road(&self, j: usize, d: DVec2) -> (usize, bool) {
        self.roads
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
            .expect("every junction arm starts a road")
    }

    /// Connectors: a lane for every legal movement (left, right, straight;
    /// no U-turns) from each arm's incoming lane to another arm's outgoing
    /// one, appended after the road lanes.
    pub(super) fn connectors(&mut self) -> Result<(), ImportError> {
        for (j, al) in self.arm_lanes.iter().enumerate() {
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
                    let start = *self.lanes[a.incoming].points.last().unwrap();
                    let end = self.lanes[b.outgoing].points[0];
                    let points = if movement == Movement::Straight {
                        vec![start, end]
                    } else {
                        match turn_arc(start, end, din, dout) {
                            Some(arc) => arc,
                            None => {
                                return Err(self.graph_error(format!(
                                    "junction {j}: arms are not perpendicular, no arc fits"
                                )));
                            }
                        }
                    };
                    let id = self.lanes.len();
                    self.lanes.push(Lane::new(
                        id,
                        LaneKind::Connector {
                            junction: j,
                            movement,
                        },
                        points,
                        vec![b.outgoing],
                    ));
                    self.lanes[a.incoming].successors.push(id);
                }
            }
        }
        Ok(())
    }

    /// Lights: one per approach, at CARLA's position where one is near
    /// (each CARLA light used once), else at the default spot.
    pub(super) fn place_lights(&mut self) {
        let h = self.opts.junction_half_size;
        let mut lights = Vec::new();
        let mut carla = self.opts.lights.clone().unwrap_or_default();
        for (j, al) in self.arm_lanes.iter().enumerate() {
            for a in al {
                let din = -a.dir;
                let default = self.junctions[j].centre
                    + a.dir * (h + 5.0)
                    + right_of(din) * (self.opts.lane_width + 0.6);
                let nearest = carla
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (i, p.distance(default)))
                    .filter(|(_, d)| *d < 6.0)
                    .min_by(|x, y| x.1.total_cmp(&y.1));
                let pos = match nearest {
                    Some((i, _)) => {
                        self.report.lights_matched += 1;
                        carla.swap_remove(i)
                    }
                    None => {
                        self.report.lights_defaulted += 1;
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
        self.report.lights_unused = carla;
        self.lights = lights;
    }

    /// Spawn points: evenly along the road lanes, away from junction areas.
    pub(super) fn place_spawn_points(&mut self) -> Result<(), ImportError> {
        let m = self.opts.spawn_margin;
        let usable: Vec<(usize, f64)> = self
            .lanes
            .iter()
            .filter(|l| matches!(l.kind, LaneKind::Road { .. }))
            .map(|l| (l.id, (l.length() - 2.0 * m).max(0.0)))
            .collect();
        let total: f64 = usable.iter().map(|u| u.1).sum();
        if self.opts.spawn_points == 0 || total <= 0.0 {
            return Err(self.graph_error("no room for spawn points".into()));
        }
        let spacing = total / self.opts.spawn_points as f64;
        self.report.spawn_spacing = spacing;
        let mut spawn_points = Vec::new();
        let (mut k, mut acc) = (0usize, 0.0);
        for (lane, len) in usable {
            while k < self.opts.spawn_points && (k as f64 + 0.5) * spacing < acc + len {
                let s = m + (k as f64 + 0.5) * spacing - acc;
                let line = &self.lanes[lane].line;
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
        self.spawn_points = spawn_points;
        Ok(())
    }

    /// The town data built so far (no scenery yet, coordinates unrounded)
    /// and the report: what the finishing steps, which need a validated
    /// town, start from.
    pub(super) fn into_data(self) -> (TownData, ImportReport) {
        let opts = self.opts;
        let data = TownData {
            name: opts.name.clone(),
            source: format!(
                "imported from CARLA 0.8.4 planner graph {} by `sim town import-carla`",
                self.graph
                    .file
                    .file_name()
                    .map(|f| f.to_string_lossy().into_owned())
                    .unwrap_or_default()
            ),
            lane_width: opts.lane_width,
            sidewalk_width: opts.sidewalk_width,
            curb_radius: opts.curb_radius,
            junctions: self.junctions,
            roads: self.roads,
            lanes: self.lanes,
            lights: self.lights,
            spawn_points: self.spawn_points,
            scenery: Scenery {
                style: opts.style.clone(),
                buildings: vec![],
                trees: vec![],
                poles: vec![],
                fences: vec![],
            },
        };
        (data, self.report)
    }
}
