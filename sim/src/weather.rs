//! Weathers: CARLA 0.8.4's presets 1..14 as data (`weathers/NN_Name.ron`).
//! The camera lights and shades the scene from these; the segmentation
//! never changes with weather. Values follow `CarlaWeather.ini` where it
//! gives them (rain, puddles, sun angle and strength) and CARLA 0.9's
//! presets for the rest (cloudiness).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::DataError;
use crate::town::Rgb;

/// CARLA's preset names by id (0 is CARLA's default, ClearNoon's look).
pub const CARLA_NAMES: [&str; 15] = [
    "Default",
    "ClearNoon",
    "CloudyNoon",
    "WetNoon",
    "WetCloudyNoon",
    "MidRainyNoon",
    "HardRainNoon",
    "SoftRainNoon",
    "ClearSunset",
    "CloudySunset",
    "WetSunset",
    "WetCloudySunset",
    "MidRainSunset",
    "HardRainSunset",
    "SoftRainSunset",
];

/// The weathers NoCrash trains in and tests in.
pub const TRAIN: [u8; 4] = [1, 3, 6, 8];
/// NoCrash's new weathers.
pub const TEST: [u8; 2] = [10, 14];

/// One weather preset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Weather {
    /// CARLA's id, 1..=14.
    pub id: u8,
    /// CARLA's preset name.
    pub name: String,
    /// Sun height above the horizon, degrees.
    pub sun_altitude_deg: f64,
    /// Sun direction, degrees counter-clockwise from east.
    pub sun_azimuth_deg: f64,
    /// Colour of direct sunlight.
    pub sun_color: Rgb,
    /// Strength of direct sunlight in [0, 1] (clouds take the rest).
    pub sun_intensity: f64,
    /// Sky colour overhead.
    pub sky_zenith: Rgb,
    /// Sky colour at the horizon (also the haze colour).
    pub sky_horizon: Rgb,
    /// Diffuse light in [0, 1].
    pub ambient: f64,
    /// Cloud cover in [0, 1].
    pub cloudiness: f64,
    /// Rain in [0, 1] (streaks and haze).
    pub rain: f64,
    /// Puddle cover of the road in [0, 1].
    pub puddles: f64,
    /// Darkening and gloss of wet surfaces in [0, 1].
    pub wetness: f64,
    /// Distance at which haze hides everything, m.
    pub visibility_m: f64,
}

use crate::data_error::line_of;

impl Weather {
    /// Parses and checks a weather file's text; `file` names it in errors.
    pub fn from_ron(src: &str, file: impl Into<PathBuf>) -> Result<Self, DataError> {
        let file = file.into();
        let w: Weather = ron::Options::default()
            .from_str(src)
            .map_err(|e| DataError::ron(file.clone(), &e))?;
        let bad = |field: &str, message: String| DataError {
            file: file.clone(),
            line: line_of(src, field),
            field: field.into(),
            message,
        };
        if !(1..=14).contains(&w.id) {
            return Err(bad(
                "id",
                format!("CARLA's weather ids are 1..14, found {}", w.id),
            ));
        }
        if w.name != CARLA_NAMES[w.id as usize] {
            return Err(bad(
                "name",
                format!(
                    "weather {} is CARLA's {:?}, not {:?}",
                    w.id, CARLA_NAMES[w.id as usize], w.name
                ),
            ));
        }
        for (field, v) in [
            ("sun_intensity", w.sun_intensity),
            ("ambient", w.ambient),
            ("cloudiness", w.cloudiness),
            ("rain", w.rain),
            ("puddles", w.puddles),
            ("wetness", w.wetness),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(bad(field, format!("must be in [0, 1], found {v}")));
            }
        }
        if !(-90.0..=90.0).contains(&w.sun_altitude_deg) {
            return Err(bad(
                "sun_altitude_deg",
                format!("must be in [-90, 90], found {}", w.sun_altitude_deg),
            ));
        }
        if !w.sun_azimuth_deg.is_finite() {
            return Err(bad("sun_azimuth_deg", "must be a finite number".into()));
        }
        if !(w.visibility_m.is_finite() && w.visibility_m > 0.0) {
            return Err(bad(
                "visibility_m",
                format!("must be a positive distance, found {}", w.visibility_m),
            ));
        }
        Ok(w)
    }

    /// Reads a weather file.
    pub fn load(path: &Path) -> Result<Self, DataError> {
        let src = std::fs::read_to_string(path).map_err(|e| DataError::unreadable(path, &e))?;
        Self::from_ron(&src, path)
    }

    /// Reads preset `id` from `dir` (`NN_Name.ron`).
    pub fn load_id(dir: &Path, id: u8) -> Result<Self, DataError> {
        let name = CARLA_NAMES
            .get(id as usize)
            .filter(|_| id >= 1)
            .ok_or_else(|| DataError {
                file: dir.to_path_buf(),
                line: None,
                field: String::new(),
                message: format!("there is no weather {id}: CARLA's ids are 1..14"),
            })?;
        let w = Self::load(&dir.join(format!("{id:02}_{name}.ron")))?;
        if w.id != id {
            return Err(DataError {
                file: dir.join(format!("{id:02}_{name}.ron")),
                line: None,
                field: "id".into(),
                message: format!("file of weather {id} says id {}", w.id),
            });
        }
        Ok(w)
    }

    /// All 14 presets from the workspace's `weathers/`, by id.
    pub fn all() -> Result<Vec<Self>, DataError> {
        let dir = crate::assets::data_root().join("weathers");
        (1..=14).map(|id| Self::load_id(&dir, id)).collect()
    }

    /// Unit vector towards the sun (x east, y north, z up).
    pub fn sun_direction(&self) -> [f64; 3] {
        let (alt, az) = (
            self.sun_altitude_deg.to_radians(),
            self.sun_azimuth_deg.to_radians(),
        );
        [alt.cos() * az.cos(), alt.cos() * az.sin(), alt.sin()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_fourteen_presets_load_and_differ() {
        let all = Weather::all().unwrap();
        assert_eq!(all.len(), 14);
        for (i, w) in all.iter().enumerate() {
            assert_eq!(w.id as usize, i + 1);
            assert_eq!(w.name, CARLA_NAMES[i + 1]);
        }
        // The training and test weathers are pairwise distinct in look.
        let look = |w: &Weather| {
            (
                w.sun_altitude_deg,
                w.cloudiness,
                w.rain,
                w.puddles,
                w.sky_zenith,
            )
        };
        let ids: Vec<u8> = TRAIN.iter().chain(&TEST).copied().collect();
        for (k, a) in ids.iter().enumerate() {
            for b in &ids[k + 1..] {
                assert_ne!(
                    look(&all[*a as usize - 1]),
                    look(&all[*b as usize - 1]),
                    "{a} vs {b}"
                );
            }
        }
        assert!(all[7].sun_direction()[2] < 0.1, "sunset sun is low");
        assert!(all[0].sun_direction()[2] > 0.7, "noon sun is high");
        assert!(all[5].rain > all[6].rain && all[5].visibility_m < all[0].visibility_m);
    }

    #[test]
    fn bad_weather_files_name_line_and_field() {
        let src =
            std::fs::read_to_string(crate::assets::data_root().join("weathers/03_WetNoon.ron"))
                .unwrap();
        let e = Weather::from_ron(&src.replace("rain: 0.0", "rain: 1.5"), "w.ron")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!(
                "w.ron:{}: rain: must be in [0, 1], found 1.5",
                line_of(&src, "rain").unwrap()
            )
        );
        let e = Weather::from_ron(&src.replace("name: \"WetNoon\"", "name: \"Wet\""), "w.ron")
            .unwrap_err()
            .to_string();
        assert!(e.contains("name: weather 3 is CARLA's \"WetNoon\""), "{e}");
        let e = Weather::from_ron(&src.replace("  rain:", "  rian: 0.0,\n  rain:"), "w.ron")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&format!("w.ron:{}:", line_of(&src, "rain").unwrap()))
                && e.contains("rian"),
            "{e}"
        );
        let e = Weather::load_id(Path::new("/nowhere"), 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("there is no weather 0"), "{e}");
    }
}
