//! A uniform grid over the town that lists, per cell, the road centre-line
//! segments and junctions that can influence a point in that cell. Every
//! vehicle asks "what surface am I on" for every frame (and for every 10 cm
//! of its footprint), so a query touches one cell and a handful of segments.

use glam::DVec2;

/// Side of one grid cell, metres. Small enough that a cell sees only the
/// few segments of one road or junction, large enough to keep the grid small.
pub const CELL: f64 = 4.0;

/// One straight piece of a road's centre line.
#[derive(Clone, Copy, Debug)]
pub struct CentreSegment {
    /// Start point.
    pub a: DVec2,
    /// Unit direction (the road's `from → to` sense).
    pub dir: DVec2,
    /// Length, metres.
    pub len: f64,
    /// The road it belongs to.
    pub road: u32,
}

/// Cell lists in compressed-row form: cell `c` owns `items[start[c]..start[c+1]]`.
#[derive(Clone, Debug, Default)]
struct Buckets {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Buckets {
    fn build(cells: usize, lists: impl Fn(&mut dyn FnMut(usize, u32))) -> Self {
        let mut count = vec![0u32; cells + 1];
        lists(&mut |c, _| count[c + 1] += 1);
        for i in 0..cells {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; count[cells] as usize];
        lists(&mut |c, item| {
            items[fill[c] as usize] = item;
            fill[c] += 1;
        });
        Self {
            start: count,
            items,
        }
    }

    fn get(&self, c: usize) -> &[u32] {
        &self.items[self.start[c] as usize..self.start[c + 1] as usize]
    }
}

/// The grid.
#[derive(Clone, Debug, Default)]
pub struct Grid {
    origin: DVec2,
    nx: usize,
    ny: usize,
    segments: Vec<CentreSegment>,
    seg_cells: Buckets,
    junction_cells: Buckets,
}

impl Grid {
    /// Builds the grid over `segments` (each influencing points within
    /// `reach` metres) and junction squares (`(centre, half_size)`).
    pub fn build(segments: Vec<CentreSegment>, reach: f64, junctions: &[(DVec2, f64)]) -> Self {
        let mut lo = DVec2::splat(f64::INFINITY);
        let mut hi = DVec2::splat(f64::NEG_INFINITY);
        for s in &segments {
            for p in [s.a, s.a + s.dir * s.len] {
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        for (c, h) in junctions {
            lo = lo.min(*c - *h);
            hi = hi.max(*c + *h);
        }
        if !lo.is_finite() {
            return Self::default();
        }
        let margin = reach + CELL;
        let origin = lo - margin;
        let ext = hi + margin - origin;
        let nx = (ext.x / CELL).ceil() as usize;
        let ny = (ext.y / CELL).ceil() as usize;
        let mut grid = Self {
            origin,
            nx,
            ny,
            segments,
            ..Self::default()
        };
        let cell_range = |lo: DVec2, hi: DVec2| {
            let a = ((lo - origin) / CELL).floor();
            let b = ((hi - origin) / CELL).floor();
            (
                a.x.max(0.0) as usize..=(b.x as usize).min(nx - 1),
                a.y.max(0.0) as usize..=(b.y as usize).min(ny - 1),
            )
        };
        let segs = &grid.segments;
        grid.seg_cells = Buckets::build(nx * ny, |push| {
            for (i, s) in segs.iter().enumerate() {
                let b = s.a + s.dir * s.len;
                // Cells whose square comes within `reach` of the segment.
                let (xs, ys) = cell_range(s.a.min(b) - reach, s.a.max(b) + reach);
                for y in ys.clone() {
                    for x in xs.clone() {
                        let centre = origin + (DVec2::new(x as f64, y as f64) + 0.5) * CELL;
                        let (_, d) = crate::geom::project_on_segment(centre, s.a, b);
                        if d <= reach + CELL * std::f64::consts::FRAC_1_SQRT_2 + 1e-9 {
                            push(y * nx + x, i as u32);
                        }
                    }
                }
            }
        });
        grid.junction_cells = Buckets::build(nx * ny, |push| {
            for (j, (c, h)) in junctions.iter().enumerate() {
                let (xs, ys) = cell_range(*c - *h, *c + *h);
                for y in ys.clone() {
                    for x in xs.clone() {
                        push(y * nx + x, j as u32);
                    }
                }
            }
        });
        grid
    }

    #[inline]
    fn cell(&self, p: DVec2) -> Option<usize> {
        let q = (p - self.origin) / CELL;
        if q.x < 0.0 || q.y < 0.0 {
            return None;
        }
        let (x, y) = (q.x as usize, q.y as usize);
        (x < self.nx && y < self.ny).then_some(y * self.nx + x)
    }

    /// Centre-line segments near `p`.
    #[inline]
    pub fn segments_near(&self, p: DVec2) -> impl Iterator<Item = &CentreSegment> {
        let items = self.cell(p).map_or(&[][..], |c| self.seg_cells.get(c));
        items.iter().map(|&i| &self.segments[i as usize])
    }

    /// Junctions whose square may contain `p`.
    #[inline]
    pub fn junctions_near(&self, p: DVec2) -> &[u32] {
        self.cell(p).map_or(&[][..], |c| self.junction_cells.get(c))
    }

    /// Area covered by the grid: (min corner, max corner).
    pub fn bounds(&self) -> (DVec2, DVec2) {
        (
            self.origin,
            self.origin + DVec2::new(self.nx as f64, self.ny as f64) * CELL,
        )
    }
}
