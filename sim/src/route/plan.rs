//! A* over lanes, from a point on one lane to a point on another.

use glam::DVec2;
use pathfinding::directed::astar::astar;

use super::{Command, REACH_GOAL_M, TURN_LOOKAHEAD_M};
use crate::geom::Polyline;
use crate::town::{LaneId, LaneKind, Movement, Town};

/// Why no route was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RouteError {
    /// A spawn point index beyond the town's list.
    #[error("{town} has {count} spawn points, there is no spawn point {index}")]
    NoSpawnPoint {
        /// Town name.
        town: String,
        /// Its number of spawn points.
        count: usize,
        /// The index asked for.
        index: usize,
    },
    /// The goal cannot be reached from the start.
    #[error("no route from lane {from} to lane {to}")]
    Unreachable {
        /// Start lane.
        from: LaneId,
        /// Goal lane.
        to: LaneId,
    },
}

/// A planned route: the lanes in order, the centre-line polyline from start
/// to goal, and the junction movements along it.
#[derive(Clone, Debug)]
pub struct Route {
    /// Lanes driven, in order.
    pub lanes: Vec<LaneId>,
    /// Centre line from start to goal.
    pub line: Polyline,
    /// Junction crossings: (start, end distance along the route, turn).
    pub crossings: Vec<(f64, f64, Command)>,
    /// For each crossing, the lane that enters it (whose light governs it);
    /// `None` when the route starts inside the junction.
    pub approaches: Vec<Option<LaneId>>,
}

fn mm(x: f64) -> u64 {
    (x * 1000.0).round().max(0.0) as u64
}

#[derive(Clone, Copy, PartialEq, Eq, Hash)]
enum Node {
    Start,
    Lane(LaneId),
}

/// Plans the shortest route from distance `s0` on lane `from` to `s1` on `to`.
pub fn plan(town: &Town, from: (LaneId, f64), to: (LaneId, f64)) -> Result<Route, RouteError> {
    let ((la, sa), (lb, sb)) = (from, to);
    let goal = town.lane(lb).line.point_at(sb);
    let lanes = if la == lb && sb >= sa {
        vec![la]
    } else {
        let rest = town.lane(la).length() - sa;
        let cost = |l: LaneId| if l == lb { sb } else { town.lane(l).length() };
        let (path, _) = astar(
            &Node::Start,
            |n| {
                let (lane, extra) = match n {
                    Node::Start => (la, rest),
                    Node::Lane(l) => (*l, 0.0),
                };
                town.lane(lane)
                    .successors
                    .iter()
                    .map(move |&s| (Node::Lane(s), mm(extra + cost(s))))
                    .collect::<Vec<_>>()
            },
            |n| match n {
                Node::Lane(l) if *l != lb => {
                    let end = *town.lane(*l).points.last().unwrap();
                    (mm(end.distance(goal)) as f64 * 0.999) as u64
                }
                _ => 0,
            },
            |n| *n == Node::Lane(lb),
        )
        .ok_or(RouteError::Unreachable { from: la, to: lb })?;
        std::iter::once(la)
            .chain(path.into_iter().filter_map(|n| match n {
                Node::Lane(l) => Some(l),
                Node::Start => None,
            }))
            .collect()
    };
    let mut points: Vec<DVec2> = Vec::new();
    let mut crossings = Vec::new();
    let mut approaches = Vec::new();
    let mut acc = 0.0;
    for (i, &l) in lanes.iter().enumerate() {
        let line = &town.lane(l).line;
        let s0 = if i == 0 { sa } else { 0.0 };
        let s1 = if i + 1 == lanes.len() {
            sb
        } else {
            line.length()
        };
        points.push(line.point_at(s0));
        for (p, c) in line.points().iter().zip(line.cumulative()) {
            if *c > s0 && *c < s1 {
                points.push(*p);
            }
        }
        points.push(line.point_at(s1));
        if let LaneKind::Connector { movement, .. } = town.lane(l).kind {
            let cmd = match movement {
                Movement::Left => Command::Left,
                Movement::Right => Command::Right,
                Movement::Straight => Command::Straight,
            };
            crossings.push((acc, acc + (s1 - s0), cmd));
            approaches.push(i.checked_sub(1).map(|k| lanes[k]));
        }
        acc += s1 - s0;
    }
    Ok(Route {
        lanes,
        line: Polyline::new(points),
        crossings,
        approaches,
    })
}

/// Plans the route between two numbered spawn points.
pub fn plan_spawns(town: &Town, from: usize, to: usize) -> Result<Route, RouteError> {
    let sp = town.spawn_points();
    let get = |index: usize| {
        sp.get(index).ok_or(RouteError::NoSpawnPoint {
            town: town.name().to_string(),
            count: sp.len(),
            index,
        })
    };
    let (a, b) = (get(from)?, get(to)?);
    plan(town, (a.lane, a.s), (b.lane, b.s))
}

impl Route {
    /// Length in metres.
    pub fn length(&self) -> f64 {
        self.line.length()
    }

    /// The command at distance `s` along the route: the next junction's turn
    /// from [`TURN_LOOKAHEAD_M`] before it until it is crossed, REACH_GOAL in
    /// the last [`REACH_GOAL_M`], LANE_FOLLOW otherwise.
    pub fn command_at(&self, s: f64) -> Command {
        if s >= self.length() - REACH_GOAL_M {
            return Command::ReachGoal;
        }
        match self.crossings.iter().find(|c| c.1 > s) {
            Some(&(start, _, cmd)) if s >= start - TURN_LOOKAHEAD_M => cmd,
            _ => Command::LaneFollow,
        }
    }

    /// The route cut into stretches of one command: (from, to, command).
    pub fn command_spans(&self) -> Vec<(f64, f64, Command)> {
        let mut cuts = vec![0.0, self.length(), (self.length() - REACH_GOAL_M).max(0.0)];
        for &(a, b, _) in &self.crossings {
            cuts.extend([(a - TURN_LOOKAHEAD_M).max(0.0), b]);
        }
        cuts.retain(|c| *c <= self.length());
        cuts.sort_by(f64::total_cmp);
        cuts.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        let mut spans: Vec<(f64, f64, Command)> = Vec::new();
        for w in cuts.windows(2) {
            let cmd = self.command_at((w[0] + w[1]) / 2.0);
            match spans.last_mut() {
                Some(last) if last.2 == cmd => last.1 = w[1],
                _ => spans.push((w[0], w[1], cmd)),
            }
        }
        spans
    }

    /// Turns taken at junctions, in order.
    pub fn turns(&self) -> Vec<Command> {
        self.crossings.iter().map(|c| c.2).collect()
    }
}
