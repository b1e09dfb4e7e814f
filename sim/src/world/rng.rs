//! One seeded random stream per purpose, so adding a draw in one part of the
//! world never changes what another part sees.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// What a stream is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// Where vehicles start, their sizes and colours.
    VehicleSpawn = 1,
    /// Vehicles' route choices and speeds.
    VehicleRoute = 2,
    /// Where pedestrians start and how fast they walk.
    PedestrianSpawn = 3,
    /// Pedestrians' decisions (turning, crossing).
    PedestrianWalk = 4,
    /// Traffic-light phase offsets.
    Lights = 5,
    /// The collector's noise injection: which episodes, when, how strong.
    Noise = 6,
    /// The collector's episode plan: weather, traffic, start, goal, length.
    Episode = 7,
}

/// The stream for `purpose` in a scenario with `seed`.
pub fn stream(seed: u64, purpose: Purpose) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(purpose as u64);
    rng
}
