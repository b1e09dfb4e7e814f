//! Commands about a town itself, with no world stepping: its statistics
//! (`info`), its map (`map`), a suite's routes through it (`routes`) and
//! building town files (`town import-carla`). They are grouped because each
//! reads or writes a town and nothing moves in it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Subcommand;
use sim::carla::{ImportOptions, PlannerGraph, RouteShape};
use sim::map::MapOptions;
use sim::route::{corl2017_timeout_s, nocrash_timeout_s, plan_spawns};
use sim::suite::PoseLists;
use sim::town::Style;
use sim::{assets, fsutil};

use crate::common::{emit, load_town};

/// `sim info`: print a town's statistics.
#[derive(clap::Args)]
pub struct InfoArgs {
    /// Town name (towns/NAME.ron) or path.
    #[arg(long, default_value = "Town01")]
    town: String,
    /// Grid step for the area figures, metres.
    #[arg(long, default_value_t = 0.1)]
    step: f64,
}

/// `sim map`: draw a bird's-eye map of a town, optionally with a route.
#[derive(clap::Args)]
pub struct MapArgs {
    /// Town name (towns/NAME.ron) or path.
    #[arg(long, default_value = "Town01")]
    town: String,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
    /// Route to draw, as START:GOAL spawn-point numbers (e.g. 105:29).
    #[arg(long)]
    route: Option<String>,
    /// Pixels per metre.
    #[arg(long, default_value_t = 3.0)]
    scale: f64,
    /// Leave spawn-point numbers out.
    #[arg(long)]
    no_labels: bool,
}

/// `sim routes`: list the routes of a suite's pose pairs in a town.
#[derive(clap::Args)]
pub struct RoutesArgs {
    /// Suite name (suites/NAME.ron) or path: nocrash, corl2017.
    #[arg(long, default_value = "nocrash")]
    suite: String,
    /// Town name (towns/NAME.ron) or path.
    #[arg(long, default_value = "Town01")]
    town: String,
}

/// `sim town`: town files.
#[derive(clap::Args)]
pub struct TownArgs {
    #[command(subcommand)]
    command: TownCmd,
}

#[derive(Subcommand)]
enum TownCmd {
    /// Build a town file from a CARLA 0.8.4 planner graph (Town0x.txt).
    ImportCarla(ImportCarlaArgs),
}

/// `sim town import-carla`: build a town file from a CARLA planner graph.
#[derive(clap::Args)]
struct ImportCarlaArgs {
    /// The planner file.
    file: PathBuf,
    /// Output town file.
    #[arg(long)]
    out: PathBuf,
    /// Town name (default: the file's stem).
    #[arg(long)]
    name: Option<String>,
    /// CARLA traffic-light positions (`x y` per line).
    #[arg(long)]
    lights: Option<PathBuf>,
    /// Style file (RON) for the scenery.
    #[arg(long)]
    style: PathBuf,
    /// Number of spawn points.
    #[arg(long, default_value_t = 152)]
    spawn_points: usize,
    /// Seed for scenery placement and spawn numbering.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Number spawn points so this suite's `straight` pairs route with no
    /// turn and its `one_curve` pairs with one (e.g. suites/corl2017.ron).
    #[arg(long)]
    shape_suite: Option<PathBuf>,
}

/// `sim info`.
pub fn run_info(args: InfoArgs) -> Result<()> {
    let InfoArgs { town, step } = args;
    if step.is_nan() || step <= 0.0 {
        bail!("--step must be positive");
    }
    let t = load_town(&town)?;
    let s = t.stats(step);
    let rows: Vec<(&str, String)> = vec![
        ("T-junctions", s.t_junctions.to_string()),
        ("other junctions", s.other_junctions.to_string()),
        ("corners (90° bends)", s.corners.to_string()),
        ("roads (two-lane)", s.roads.to_string()),
        ("traffic lights", s.lights.to_string()),
        ("spawn points", s.spawn_points.to_string()),
        (
            "road centre line",
            format!("{:.3} km", s.centre_line_m / 1000.0),
        ),
        ("road lanes", format!("{:.3} km", s.road_lanes_m / 1000.0)),
        (
            "junction connectors",
            format!("{} ({:.3} km)", s.connectors, s.connectors_m / 1000.0),
        ),
        (
            "road area (incl. junctions)",
            format!("{:.0} m²", s.road_area_m2),
        ),
        ("junction area", format!("{:.0} m²", s.junction_area_m2)),
        ("sidewalk area", format!("{:.0} m²", s.sidewalk_area_m2)),
        (
            "buildings / trees / poles / fences",
            format!(
                "{} / {} / {} / {}",
                s.scenery[0], s.scenery[1], s.scenery[2], s.scenery[3]
            ),
        ),
    ];
    let mut text = String::new();
    writeln!(text, "| {} | |\n|---|---:|", t.name())?;
    for (k, v) in rows {
        writeln!(text, "| {k} | {v} |")?;
    }
    emit(&text)
}

/// `sim map`.
pub fn run_map(args: MapArgs) -> Result<()> {
    let MapArgs {
        town,
        out,
        route,
        scale,
        no_labels,
    } = args;
    if !(0.0..=20.0).contains(&scale) || scale == 0.0 {
        bail!("--scale must be in (0, 20] pixels per metre");
    }
    let t = load_town(&town)?;
    let route = match route {
        Some(r) => {
            let (a, b) = parse_pair(&r)?;
            let rt = plan_spawns(&t, a, b)?;
            let turns: Vec<String> = rt.turns().iter().map(|c| c.name().to_string()).collect();
            let caption = format!(
                "{a} -> {b}: {:.0} m, timeout {:.0} s, {}",
                rt.length(),
                nocrash_timeout_s(rt.length()),
                turns.join(" ")
            );
            Some((rt, caption))
        }
        None => None,
    };
    let img = sim::map::draw(
        &t,
        &MapOptions {
            scale,
            spawn_points: true,
            spawn_labels: !no_labels,
            legend_lines: 0,
            route,
        },
    );
    fsutil::write_png(&out, &img).with_context(|| format!("writing {}", out.display()))?;
    let mut text = String::new();
    writeln!(
        text,
        "wrote {} ({}×{} px)",
        out.display(),
        img.width(),
        img.height()
    )?;
    emit(&text)
}

/// Parses a route as `START:GOAL` spawn-point numbers.
fn parse_pair(s: &str) -> Result<(usize, usize)> {
    let (a, b) = s
        .split_once(':')
        .context("a route is START:GOAL, e.g. 105:29")?;
    Ok((
        a.trim().parse().context("START is not a number")?,
        b.trim().parse().context("GOAL is not a number")?,
    ))
}

/// `sim routes`.
pub fn run_routes(args: RoutesArgs) -> Result<()> {
    let RoutesArgs { suite, town } = args;
    let t = load_town(&town)?;
    let lists = PoseLists::load(&assets::suite_path(&suite))?;
    let Some(tasks) = lists.poses.get(t.name()) else {
        bail!("suite {} has no poses for {}", lists.name, t.name());
    };
    let mut text = String::new();
    writeln!(
        text,
        "| {} {} | start | goal | length (m) | timeout (s) | turns |\n|---|---:|---:|---:|---:|---|",
        lists.name,
        t.name()
    )?;
    // Each suite's own timeout rule.
    let timeout = if lists.name.to_lowercase().starts_with("corl") {
        corl2017_timeout_s
    } else {
        nocrash_timeout_s
    };
    let mut total = 0usize;
    for (task, pairs) in tasks {
        for (i, (a, b)) in pairs.iter().enumerate() {
            let r =
                plan_spawns(&t, *a, *b).with_context(|| format!("{task} pair {i} ({a}-{b})"))?;
            let turns: Vec<&str> = r.turns().iter().map(|c| c.name()).collect();
            writeln!(
                text,
                "| {task} #{i} | {a} | {b} | {:.1} | {:.1} | {} |",
                r.length(),
                timeout(r.length()),
                turns.join(" ")
            )?;
            total += 1;
        }
    }
    writeln!(text, "\n{total} routes, all planned.")?;
    emit(&text)
}

/// `sim town ...`.
pub fn run_town(args: TownArgs) -> Result<()> {
    match args.command {
        TownCmd::ImportCarla(args) => run_import_carla(args),
    }
}

/// `sim town import-carla`.
fn run_import_carla(args: ImportCarlaArgs) -> Result<()> {
    let ImportCarlaArgs {
        file,
        out,
        name,
        lights,
        style,
        spawn_points,
        seed,
        shape_suite,
    } = args;
    let graph = PlannerGraph::read(&file)?;
    let style = Style::load(&style)?;
    let name = name.unwrap_or_else(|| {
        file.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    let mut opts = ImportOptions::new(&name, style);
    opts.spawn_points = spawn_points;
    opts.seed = seed;
    if let Some(path) = &shape_suite {
        opts.shapes.extend(route_shapes(path, &name)?);
    }
    if let Some(l) = &lights {
        opts.lights = Some(sim::carla::read_lights(l)?);
    }
    let (town, report) = sim::carla::import(&graph, &opts)?;
    town.save(&out)
        .with_context(|| format!("writing {}", out.display()))?;
    let mut text = String::new();
    writeln!(
        text,
        "wrote {}: {} junctions, {} roads, {} lanes, {} lights ({} at CARLA's positions, {} unmatched CARLA lights), {} spawn points every {:.1} m, {} of {} route shapes met",
        out.display(),
        town.junctions().len(),
        town.roads().len(),
        town.lanes().len(),
        town.lights().len(),
        report.lights_matched,
        report.lights_unused.len(),
        town.spawn_points().len(),
        report.spawn_spacing,
        report.shapes.0 - report.shapes.1,
        report.shapes.0
    )?;
    emit(&text)
}

/// The route shapes a suite asks of town `name`: its `straight` pairs with
/// no turn, its `one_curve` pairs with one.
fn route_shapes(suite: &Path, name: &str) -> Result<Vec<RouteShape>> {
    let lists = PoseLists::load(suite)?;
    let mut shapes = Vec::new();
    for (task, pairs) in lists.poses.get(name).into_iter().flatten() {
        let turns = match task.as_str() {
            "straight" => 0,
            "one_curve" => 1,
            _ => continue,
        };
        shapes.extend(
            pairs
                .iter()
                .map(|&(start, goal)| RouteShape { start, goal, turns }),
        );
    }
    Ok(shapes)
}
