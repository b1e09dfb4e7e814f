//! Which spawn point gets which number. CARLA's player-start numbering is
//! not published, but its CoRL2017 pose lists say what some pairs are: a
//! "straight" pair is a route without a turn, a "one curve" pair has exactly
//! one. The importer numbers its spawn points so those promises hold, by a
//! seeded local search over permutations of the evenly spaced spawn slots.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::route::{Command, plan_spawns};
use crate::town::Town;

/// A promise a pose list makes about one pair of spawn numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RouteShape {
    /// Start spawn number.
    pub start: usize,
    /// Goal spawn number.
    pub goal: usize,
    /// Left or right turns the route takes.
    pub turns: usize,
}

/// Annealing runs and swaps per run.
const RESTARTS: u64 = 6;
const STEPS: usize = 400_000;

/// Routes shorter than this do not count as a benchmark route, metres.
pub const MIN_SHAPED_ROUTE_M: f64 = 50.0;

/// Turns and length of the route between every pair of spawn slots.
struct Table {
    n: usize,
    turns: Vec<u8>,
    long: Vec<bool>,
}

impl Table {
    fn new(town: &Town) -> Self {
        let n = town.spawn_points().len();
        let mut turns = vec![u8::MAX; n * n];
        let mut long = vec![false; n * n];
        for a in 0..n {
            for b in 0..n {
                if a == b {
                    continue;
                }
                if let Ok(r) = plan_spawns(town, a, b) {
                    let t = r
                        .turns()
                        .iter()
                        .filter(|c| matches!(c, Command::Left | Command::Right))
                        .count();
                    turns[a * n + b] = t.min(254) as u8;
                    long[a * n + b] = r.length() >= MIN_SHAPED_ROUTE_M;
                }
            }
        }
        Self { n, turns, long }
    }

    fn cost(&self, slot: &[usize], s: &RouteShape) -> u32 {
        let k = slot[s.start] * self.n + slot[s.goal];
        if slot[s.start] == slot[s.goal] {
            return 100;
        }
        (self.turns[k] as i32 - s.turns as i32).unsigned_abs() + u32::from(!self.long[k])
    }
}

/// Returns `slot[number]`: the spawn slot (index into the town's evenly
/// spaced spawn points) that gets each number, and how many shapes failed.
pub fn number_spawns(town: &Town, shapes: &[RouteShape], seed: u64) -> (Vec<usize>, usize) {
    let n = town.spawn_points().len();
    let mut slot: Vec<usize> = (0..n).collect();
    let shapes: Vec<RouteShape> = shapes
        .iter()
        .copied()
        .filter(|s| s.start < n && s.goal < n)
        .collect();
    if shapes.is_empty() {
        return (slot, 0);
    }
    let table = Table::new(town);
    let total = |slot: &[usize]| shapes.iter().map(|s| table.cost(slot, s)).sum::<u32>();
    let touched: Vec<usize> = {
        let mut v: Vec<usize> = shapes.iter().flat_map(|s| [s.start, s.goal]).collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    // Simulated annealing on swaps of a constrained number with any other,
    // restarted a few times from the plain numbering; the best run wins.
    let mut best = (total(&slot), slot.clone());
    for restart in 0..RESTARTS {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5a11_0075 ^ (restart << 32));
        let mut cur: Vec<usize> = (0..n).collect();
        let mut cost = total(&cur);
        for step in 0..STEPS {
            if cost == 0 {
                break;
            }
            let a = touched[rng.random_range(0..touched.len())];
            let b = rng.random_range(0..n);
            if a == b {
                continue;
            }
            cur.swap(a, b);
            let new = total(&cur);
            let temp = 2.0 * (1.0 - step as f64 / STEPS as f64) + 1e-3;
            if new <= cost || rng.random_bool((-(new as f64 - cost as f64) / temp).exp().min(1.0)) {
                cost = new;
            } else {
                cur.swap(a, b);
            }
        }
        if cost < best.0 {
            best = (cost, cur);
        }
        if best.0 == 0 {
            break;
        }
    }
    slot = best.1;
    let failed = shapes.iter().filter(|s| table.cost(&slot, s) > 0).count();
    (slot, failed)
}
