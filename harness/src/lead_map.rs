//! Where on the map one driver is ahead of another: each town's map with
//! every paired route drawn in the colour of the side that passed more of
//! its pairs, as wide as its lead (`bench compare --maps`). A route sign
//! test says how many routes lean each way; the map shows which, and so
//! whether a driver's lead is the town's junctions, its long routes or a
//! corner of it.

use std::collections::{BTreeMap, BTreeSet};

use sim::Town;
use sim::map::{Canvas, MapOptions};
use sim::route::Route;
use sim::town::Rgb;

use crate::pairs::{Pairing, RouteLead};
use crate::table::Score;

/// The first side's colour (it passed more of a route's pairs).
pub const A_AHEAD: Rgb = [25, 95, 230];
/// The second side's.
pub const B_AHEAD: Rgb = [240, 120, 0];
/// A route both passed as often.
pub const EVEN: Rgb = [120, 120, 120];

/// Why a map cannot be drawn.
#[derive(Debug, thiserror::Error)]
pub enum LeadMapError {
    /// A record's town cannot be loaded.
    #[error("town {0} of the records: {1}")]
    Town(String, #[source] sim::town::TownError),
    /// A record's route cannot be planned in its town.
    #[error(
        "the records' route from spawn point {start} to {goal}: {source} (has the town changed since the run?)"
    )]
    Route {
        /// The start's spawn point.
        start: usize,
        /// The goal's.
        goal: usize,
        /// What the planner said (it names the town).
        #[source]
        source: sim::route::RouteError,
    },
}

/// One score's map of one town.
pub struct LeadMap {
    /// The score whose pairs it shows.
    pub score: Score,
    /// The town, as the records name it.
    pub town: String,
    /// The picture.
    pub image: image::RgbaImage,
}

/// Pixels per metre of the maps.
const SCALE: f64 = 2.5;
/// Width of an even route, m.
const EVEN_WIDTH_M: f64 = 0.8;
/// Extra width of the score's largest lead, m; smaller leads in proportion.
const LEAD_WIDTH_M: f64 = 3.0;
/// The legend's lines: the score, two of how to read the map, and one per
/// colour.
const LEGEND_LINES: usize = 6;

/// Every score's map of every town its pairs drive in, in score order,
/// then town order; `a` and `b` name the sides in the legend. Each town
/// is loaded, drawn and its routes planned once for all scores.
pub fn draw(pairings: &[Pairing], a: &str, b: &str) -> Result<Vec<LeadMap>, LeadMapError> {
    let towns: BTreeSet<&str> = pairings
        .iter()
        .flat_map(|p| p.route_leads.iter().map(|r| r.town.as_str()))
        .collect();
    let mut maps: Vec<(usize, LeadMap)> = Vec::new();
    for name in towns {
        let town = Town::load(sim::assets::town_path(name))
            .map_err(|e| LeadMapError::Town(name.to_string(), e))?;
        let base = Canvas::new(&town, &options());
        let mut planned = BTreeMap::new();
        for (i, p) in pairings.iter().enumerate() {
            let leads: Vec<&RouteLead> = p.route_leads.iter().filter(|r| r.town == name).collect();
            if leads.is_empty() {
                continue;
            }
            let routes = leads
                .iter()
                .map(|r| plan(&town, r, &mut planned))
                .collect::<Result<Vec<Route>, _>>()?;
            let image = town_map(base.clone(), &leads, &routes, p, (a, b));
            maps.push((
                i,
                LeadMap {
                    score: p.score,
                    town: name.to_string(),
                    image,
                },
            ));
        }
    }
    maps.sort_by(|x, y| (x.0, &x.1.town).cmp(&(y.0, &y.1.town)));
    Ok(maps.into_iter().map(|(_, m)| m).collect())
}

/// Height of the band above the town that holds its name and the legend,
/// px ([`MapOptions::header_px`]): below it lie only the town and routes.
pub fn header_px() -> u32 {
    options().header_px().ceil() as u32
}

/// The base map's options: no spawn points, room for the legend.
fn options() -> MapOptions {
    MapOptions {
        scale: SCALE,
        spawn_points: false,
        spawn_labels: false,
        legend_lines: LEGEND_LINES,
        route: None,
    }
}

/// `r`'s route, planned once per town.
fn plan(
    town: &Town,
    r: &RouteLead,
    planned: &mut BTreeMap<(usize, usize), Route>,
) -> Result<Route, LeadMapError> {
    if let Some(route) = planned.get(&(r.start, r.goal)) {
        return Ok(route.clone());
    }
    let route =
        sim::route::plan_spawns(town, r.start, r.goal).map_err(|source| LeadMapError::Route {
            start: r.start,
            goal: r.goal,
            source,
        })?;
    planned.insert((r.start, r.goal), route.clone());
    Ok(route)
}

/// The score's largest lead on any route of any town, so that one
/// score's maps of two towns draw a lead alike.
fn widest(p: &Pairing) -> u64 {
    p.route_leads
        .iter()
        .map(|r| r.lead().unsigned_abs())
        .max()
        .unwrap_or(0)
}

/// One town's map: even routes first, then by growing lead, so that the
/// largest leads lie on top; the lines first, then every route's ends,
/// so that no line covers a start or a goal.
fn town_map(
    mut canvas: Canvas,
    leads: &[&RouteLead],
    routes: &[Route],
    p: &Pairing,
    (a, b): (&str, &str),
) -> image::RgbaImage {
    let widest = widest(p);
    let mut order: Vec<usize> = (0..leads.len()).collect();
    order.sort_by_key(|&i| leads[i].lead().unsigned_abs());
    let style = |lead: i64| {
        let color = match lead.signum() {
            1 => A_AHEAD,
            -1 => B_AHEAD,
            _ => EVEN,
        };
        let extra = LEAD_WIDTH_M * lead.unsigned_abs() as f64 / widest.max(1) as f64;
        (color, EVEN_WIDTH_M + extra)
    };
    for &i in &order {
        let (color, width) = style(leads[i].lead());
        canvas.route_line(&routes[i], color, width);
    }
    for &i in &order {
        let (color, width) = style(leads[i].lead());
        canvas.route_ends(&routes[i], color, width);
    }
    let count = |sign: i64| leads.iter().filter(|r| r.lead().signum() == sign).count();
    let scale = match widest {
        0 => "no route leads".to_string(),
        w => format!("the widest: {}, over all towns", pairs(w)),
    };
    let black = [
        p.score.title().to_string(),
        "each route (white dot: start) in the colour of the side".to_string(),
        format!("that passed more of its pairs, as wide as its lead ({scale})"),
    ];
    let colored = [
        (
            format!("## A = {a}: ahead on {}", n_routes(count(1))),
            A_AHEAD,
        ),
        (
            format!("## B = {b}: ahead on {}", n_routes(count(-1))),
            B_AHEAD,
        ),
        (format!("## even on {}", n_routes(count(0))), EVEN),
    ];
    debug_assert_eq!(black.len() + colored.len(), LEGEND_LINES);
    canvas.legend(&black, &colored);
    canvas.to_image()
}

/// "1 route", "3 routes".
fn n_routes(n: usize) -> String {
    format!("{n} route{}", if n == 1 { "" } else { "s" })
}

/// "1 pair", "3 pairs".
fn pairs(n: u64) -> String {
    format!("{n} pair{}", if n == 1 { "" } else { "s" })
}
