//! CARLA 0.8.4's planner road graph (`Town0x.txt`): a five-line header, then
//! one directed edge per line between nodes of a grid, `x1,y1 x2,y2 length`.

use std::path::{Path, PathBuf};

use glam::DVec2;

use super::ImportError;

/// Metres per map pixel in CARLA 0.8.4's town maps.
pub const PIXEL_M: f64 = 0.1643;
/// Map pixels per planner node (`node → pixel = (n + 2) × 50`).
pub const NODE_PX: f64 = 50.0;

/// One directed edge of the planner graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Edge {
    /// Start node (grid coordinates).
    pub from: (i32, i32),
    /// End node.
    pub to: (i32, i32),
    /// Length in nodes as the file states it.
    pub length: i32,
    /// Line of the file it came from.
    pub line: usize,
}

/// The parsed planner file.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannerGraph {
    /// File it was read from.
    pub file: PathBuf,
    /// World offset (line 1), subtracted from map coordinates.
    pub world_offset: DVec2,
    /// Map offset (line 4), added to pixel coordinates.
    pub map_offset: DVec2,
    /// Graph resolution (line 5).
    pub resolution: (i32, i32),
    /// Directed edges.
    pub edges: Vec<Edge>,
}

impl PlannerGraph {
    /// Reads a planner file.
    pub fn read(path: &Path) -> Result<Self, ImportError> {
        let src =
            std::fs::read_to_string(path).map_err(|e| ImportError::Io(path.to_path_buf(), e))?;
        Self::parse(&src, path)
    }

    /// Parses planner-file text; `file` names it in errors.
    pub fn parse(src: &str, file: &Path) -> Result<Self, ImportError> {
        let err = |line: usize, message: String| ImportError::Parse {
            file: file.to_path_buf(),
            line,
            message,
        };
        let nums = |line: usize, text: &str, want: usize| -> Result<Vec<f64>, ImportError> {
            let v: Result<Vec<f64>, _> = text
                .split([',', ' ', '\t'])
                .filter(|t| !t.is_empty())
                .map(str::parse::<f64>)
                .collect();
            match v {
                Ok(v) if v.len() == want && v.iter().all(|x| x.is_finite()) => Ok(v),
                _ => Err(err(
                    line,
                    format!("expected {want} numbers, found `{}`", text.trim()),
                )),
            }
        };
        let lines: Vec<&str> = src.lines().collect();
        if lines.len() < 5 {
            return Err(err(
                lines.len().max(1),
                "the header needs 5 lines (offsets, rotation, scale, map offset, resolution)"
                    .into(),
            ));
        }
        let wo = nums(1, lines[0], 3)?;
        nums(2, lines[1], 3)?;
        nums(3, lines[2], 3)?;
        let mo = nums(4, lines[3], 3)?;
        let res = nums(5, lines[4], 2)?;
        let int = |line: usize, x: f64| -> Result<i32, ImportError> {
            if x.fract() == 0.0 && x.abs() < 1e6 {
                Ok(x as i32)
            } else {
                Err(err(line, format!("node coordinate {x} is not an integer")))
            }
        };
        let mut edges = Vec::new();
        for (i, text) in lines.iter().enumerate().skip(5) {
            let line = i + 1;
            if text.trim().is_empty() {
                continue;
            }
            let v = nums(line, text, 5).map_err(|_| {
                err(
                    line,
                    format!(
                        "expected an edge `x1,y1 x2,y2 length`, found `{}`",
                        text.trim()
                    ),
                )
            })?;
            let e = Edge {
                from: (int(line, v[0])?, int(line, v[1])?),
                to: (int(line, v[2])?, int(line, v[3])?),
                length: int(line, v[4])?,
                line,
            };
            let (dx, dy) = (e.to.0 - e.from.0, e.to.1 - e.from.1);
            if dx != 0 && dy != 0 {
                return Err(err(line, "edge is not along a grid axis".into()));
            }
            if dx == 0 && dy == 0 {
                return Err(err(line, "edge starts and ends at the same node".into()));
            }
            if dx.abs() + dy.abs() != e.length {
                return Err(err(
                    line,
                    format!(
                        "edge length {} but its nodes are {} apart",
                        e.length,
                        dx.abs() + dy.abs()
                    ),
                ));
            }
            edges.push(e);
        }
        if edges.is_empty() {
            return Err(err(lines.len(), "the file lists no edges".into()));
        }
        for e in &edges {
            if !edges.iter().any(|r| r.from == e.to && r.to == e.from) {
                return Err(err(
                    e.line,
                    "one-way edge: its reverse is not listed (every road has two directions)"
                        .into(),
                ));
            }
            if edges
                .iter()
                .filter(|r| r.from == e.from && r.to == e.to)
                .count()
                > 1
            {
                return Err(err(e.line, "edge listed twice".into()));
            }
        }
        Ok(Self {
            file: file.to_path_buf(),
            world_offset: DVec2::new(wo[0], wo[1]),
            map_offset: DVec2::new(mo[0], mo[1]),
            resolution: (res[0] as i32, res[1] as i32),
            edges,
        })
    }

    /// CARLA world coordinates (metres, CARLA's left-handed frame) of a node.
    pub fn carla_position(&self, node: (i32, i32)) -> DVec2 {
        let px = (DVec2::new(node.0 as f64, node.1 as f64) + 2.0) * NODE_PX;
        px * PIXEL_M + self.map_offset - self.world_offset
    }

    /// Our coordinates of a node (see [`carla_to_world`]).
    pub fn position(&self, node: (i32, i32)) -> DVec2 {
        carla_to_world(self.carla_position(node))
    }
}

/// CARLA's (Unreal's) frame is left-handed: x east, y south. Ours is x east,
/// y north, so the importer mirrors y. Right-hand traffic, and every
/// left/right turn, stays what it is in CARLA.
pub fn carla_to_world(p: DVec2) -> DVec2 {
    DVec2::new(p.x, -p.y)
}

/// Reads CARLA traffic-light positions, `x y` per line in CARLA's frame,
/// and returns them in ours.
pub fn read_lights(path: &Path) -> Result<Vec<DVec2>, ImportError> {
    let src = std::fs::read_to_string(path).map_err(|e| ImportError::Io(path.to_path_buf(), e))?;
    parse_lights(&src, path)
}

/// Parses a lights file's text.
pub fn parse_lights(src: &str, file: &Path) -> Result<Vec<DVec2>, ImportError> {
    let mut out = Vec::new();
    for (i, text) in src.lines().enumerate() {
        if text.trim().is_empty() {
            continue;
        }
        let v: Vec<Option<f64>> = text.split_whitespace().map(|t| t.parse().ok()).collect();
        match v.as_slice() {
            [Some(x), Some(y)] if x.is_finite() && y.is_finite() => {
                out.push(carla_to_world(DVec2::new(*x, *y)))
            }
            _ => {
                return Err(ImportError::Parse {
                    file: file.to_path_buf(),
                    line: i + 1,
                    message: format!("expected `x y`, found `{}`", text.trim()),
                });
            }
        }
    }
    Ok(out)
}
