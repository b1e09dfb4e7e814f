//! Which of the three stop intentions a squeeze network is given: the
//! paper's supplementary ablation trains one network per kind of stop
//! (traffic light, vehicle, pedestrian) beside the one with all three.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

/// A non-empty subset of [traffic light, vehicle, pedestrian], the order
/// the dataset stores intentions in.
///
/// A left-out intention is *removed* from the network — its intentions
/// encoder has one input per kept intention — not fed as a constant: the
/// reference notes do not say how the original built its single-intention
/// squeeze networks, and removing it is the one way that cannot leak the
/// left-out signal into the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntentionSet {
    /// Stop for a red or yellow light.
    pub light: bool,
    /// Stop for a vehicle ahead.
    pub vehicle: bool,
    /// Stop for a pedestrian ahead.
    pub pedestrian: bool,
}

impl Default for IntentionSet {
    fn default() -> Self {
        Self::ALL
    }
}

impl IntentionSet {
    /// All three (SAM's squeeze network).
    pub const ALL: Self = Self {
        light: true,
        vehicle: true,
        pedestrian: true,
    };

    /// Whether it is all three.
    pub fn is_all(&self) -> bool {
        *self == Self::ALL
    }

    /// The kept intentions' columns in the stored (N, 3) order.
    pub fn columns(&self) -> Vec<i64> {
        [self.light, self.vehicle, self.pedestrian]
            .iter()
            .enumerate()
            .filter(|(_, on)| **on)
            .map(|(k, _)| k as i64)
            .collect()
    }

    /// How many are kept: the intentions encoder's input width.
    pub fn width(&self) -> i64 {
        self.columns().len() as i64
    }

    /// The kept columns of stored (N, 3) intentions (the tensor itself for
    /// all three).
    pub fn select(&self, intentions: &Tensor) -> Tensor {
        if self.is_all() {
            return intentions.shallow_clone();
        }
        let idx = Tensor::from_slice(&self.columns())
            .to_kind(Kind::Int64)
            .to_device(intentions.device());
        intentions.index_select(1, &idx)
    }
}

impl FromStr for IntentionSet {
    type Err = String;

    /// `all`, or a comma-separated list of `light`, `vehicle`,
    /// `pedestrian`.
    fn from_str(s: &str) -> Result<Self, String> {
        if s.trim() == "all" {
            return Ok(Self::ALL);
        }
        let mut set = Self {
            light: false,
            vehicle: false,
            pedestrian: false,
        };
        for name in s.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            match name {
                "light" => set.light = true,
                "vehicle" => set.vehicle = true,
                "pedestrian" => set.pedestrian = true,
                other => {
                    return Err(format!(
                        "'{other}': the intentions are light, vehicle and pedestrian (or all)"
                    ));
                }
            }
        }
        if set.width() == 0 {
            return Err("at least one intention: light, vehicle, pedestrian or all".into());
        }
        Ok(set)
    }
}

impl fmt::Display for IntentionSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_all() {
            return f.write_str("all");
        }
        let names: Vec<&str> = [
            (self.light, "light"),
            (self.vehicle, "vehicle"),
            (self.pedestrian, "pedestrian"),
        ]
        .iter()
        .filter(|(on, _)| *on)
        .map(|(_, n)| *n)
        .collect();
        f.write_str(&names.join(","))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_prints_back() {
        for s in ["all", "light", "vehicle,pedestrian", "light,pedestrian"] {
            let set: IntentionSet = s.parse().unwrap();
            assert_eq!(set.to_string(), s);
        }
        let all: IntentionSet = "light,vehicle,pedestrian".parse().unwrap();
        assert!(all.is_all());
        assert!(
            "".parse::<IntentionSet>()
                .unwrap_err()
                .contains("at least one")
        );
        assert!(
            "lights"
                .parse::<IntentionSet>()
                .unwrap_err()
                .contains("'lights'")
        );
    }

    #[test]
    fn selects_the_kept_columns_in_order() {
        let x = Tensor::from_slice(&[0.1f32, 0.2, 0.3, 0.4, 0.5, 0.6]).view([2, 3]);
        let set: IntentionSet = "light,pedestrian".parse().unwrap();
        let got: Vec<f32> = Vec::try_from(set.select(&x).view([-1])).unwrap();
        assert_eq!(got, vec![0.1, 0.3, 0.4, 0.6]);
        assert_eq!(set.width(), 2);
    }
}
