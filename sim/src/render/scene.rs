//! What a renderer keeps between frames: a town's uploaded scene (with its
//! ground under each sun met so far), and how a world's agents look.

use std::sync::{Arc, Mutex};

use super::boxes::BoxInstance;
use super::ground::GroundMap;
use crate::town::Rgb;
use crate::world::World;

/// How each agent of a world looks (paint, clothes, height): fixed for the
/// world's life, so a caller rendering many frames of it collects it once.
#[derive(Clone, Debug, Default)]
pub struct Looks {
    /// Paint of each NPC vehicle.
    pub paints: Vec<Rgb>,
    /// Clothes of each pedestrian.
    pub clothes: Vec<Rgb>,
    /// Height of each pedestrian, m.
    pub heights: Vec<f64>,
}

impl Looks {
    /// The looks of `world`'s agents.
    pub fn of(world: &World) -> Self {
        let peds = &world.walkers().pedestrians;
        Self {
            paints: world.traffic().vehicles.iter().map(|v| v.paint).collect(),
            clothes: peds.iter().map(|p| p.clothes).collect(),
            heights: peds.iter().map(|p| p.height).collect(),
        }
    }
}

/// The ground lit by one sun: the texture with the fixed boxes' shadows
/// baked into it, and the same visibility on the CPU for what moves.
pub(super) struct SunGround {
    pub(super) key: (u64, u64),
    pub(super) sunlit: Vec<u8>,
    /// The shade-height map's west and north edges and size in cells.
    pub(super) shade: (f64, f64, usize, usize),
    pub(super) bind_group: wgpu::BindGroup,
}

/// Per-town resources: the ground map, the fixed boxes, and the ground
/// texture for each sun direction met so far (built on first use: CARLA's
/// 14 presets have two suns, noon and sunset).
pub struct TownScene {
    pub(super) ground_quad: wgpu::Buffer,
    pub(super) statics: Vec<BoxInstance>,
    /// `statics[..casters]` cast baked shadows (the curbs after them do not).
    pub(super) casters: usize,
    pub(super) map: GroundMap,
    pub(super) suns: Mutex<Vec<Arc<SunGround>>>,
}

impl TownScene {
    /// The town's fixed boxes (buildings, trees, poles, fences, traffic
    /// lights, then the curbs).
    pub fn boxes(&self) -> &[BoxInstance] {
        &self.statics
    }

    /// The rasterised ground.
    pub fn ground(&self) -> &GroundMap {
        &self.map
    }

    /// How many sun directions the ground has been baked for so far.
    pub fn suns_baked(&self) -> usize {
        self.suns.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    /// Whether the ground is baked for the sun `key` already.
    pub(super) fn has_sun(&self, key: (u64, u64)) -> bool {
        let suns = self.suns.lock().unwrap_or_else(|e| e.into_inner());
        suns.iter().any(|s| s.key == key)
    }
}
