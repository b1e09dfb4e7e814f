//! The camera on the software adapter: segmentation of known views, golden
//! images, determinism, and weather changing the RGB but not the classes.

mod common;

use std::path::Path;

use sim::geom::yaw_of;
use sim::render::{CURB_HEIGHT_M, CameraImage, LIT, Renderer, class, shade_heights, sunlit};
use sim::town::LaneKind;
use sim::weather::Weather;
use sim::world::{Control, Scenario, World};

fn weather(id: u8) -> Weather {
    Weather::load_id(&sim::assets::data_root().join("weathers"), id).unwrap()
}

fn on_straight(w: &mut World, s: f64) -> usize {
    let lane = common::straight_lane(w.town());
    common::start_on(w, lane, s, 0.0);
    lane
}

fn at(img: &CameraImage, x: u32, y: u32) -> u8 {
    // Row-major, 200 columns.
    img.seg[(y * img.width + x) as usize]
}

#[test]
fn road_ahead_sky_above_and_sidewalks() {
    let t = common::town01();
    let mut r = Renderer::new().unwrap();
    let scene = r.prepare(&t).unwrap();
    let mut w = common::empty_world(&t);
    on_straight(&mut w, 20.0);
    let img = r.render(&scene, &w, &weather(1)).unwrap();
    assert_eq!(
        (img.width, img.height, img.rgb.len(), img.seg.len()),
        (200, 88, 200 * 88 * 3, 200 * 88)
    );
    assert_eq!(at(&img, 100, 85), class::ROAD, "the road under the camera");
    assert_eq!(at(&img, 100, 1), class::OTHER, "sky");
    let h = img.histogram();
    assert!(h[class::ROAD as usize] > 200 * 88 / 5, "{h:?}");
    assert!(
        h[class::ROAD_LINE as usize] > 200,
        "sidewalks and lane markings: {h:?}"
    );
    assert_eq!(
        h[class::VEHICLE as usize] + h[class::PEDESTRIAN as usize],
        0
    );
}

#[test]
fn a_vehicle_ahead_is_class_4_and_a_pedestrian_class_1() {
    let t = common::town01();
    let mut r = Renderer::new().unwrap();
    let scene = r.prepare(&t).unwrap();
    let mut w = common::empty_world(&t);
    let lane = on_straight(&mut w, 20.0);
    w.add_parked_vehicle(lane, 30.0);
    let img = r.render(&scene, &w, &weather(1)).unwrap();
    let h = img.histogram();
    assert!(h[class::VEHICLE as usize] > 150, "{h:?}");
    // The car is straight ahead: its pixels centre on the middle column.
    let cols: Vec<u32> = (0..img.seg.len() as u32)
        .filter(|i| img.seg[*i as usize] == class::VEHICLE)
        .map(|i| i % 200)
        .collect();
    let mean = cols.iter().sum::<u32>() as f64 / cols.len() as f64;
    assert!(
        (mean - 100.0).abs() < 12.0,
        "vehicle centred at column {mean:.1}"
    );

    let mut w = common::empty_world(&t);
    let lane = on_straight(&mut w, 20.0);
    let LaneKind::Road { road, .. } = t.lane(lane).kind else {
        unreachable!()
    };
    let ahead = t.lane(lane).line.point_at(30.0);
    let s = sim::geom::Polyline::new(t.roads()[road].centre.clone())
        .project(ahead)
        .s;
    w.add_crossing_pedestrian(road, s, 1.0);
    for _ in 0..25 {
        w.step(Control {
            brake: 1.0,
            ..Control::default()
        });
    }
    let h = r.render(&scene, &w, &weather(1)).unwrap().histogram();
    assert!(h[class::PEDESTRIAN as usize] > 20, "{h:?}");
}

#[test]
fn a_traffic_light_is_class_5_and_shows_its_colour() {
    let t = common::town01();
    let mut r = Renderer::new().unwrap();
    let scene = r.prepare(&t).unwrap();
    let mut w = common::empty_world(&t);
    let light = &t.lights()[0];
    let lane = t.lane(light.approach);
    let s = lane.length() - 22.0;
    w.teleport_ego(
        lane.line.point_at(s),
        yaw_of(lane.line.direction_at(s)),
        0.0,
    );
    let img = r.render(&scene, &w, &weather(1)).unwrap();
    assert!(
        img.histogram()[class::TRAFFIC_SIGN as usize] > 30,
        "{:?}",
        img.histogram()
    );
    // The lit lamp's colour is among the light's pixels.
    let state = w.measurements().lights[0];
    let lit = img.rgb.chunks_exact(3).zip(&img.seg).any(|(p, &c)| {
        c == class::TRAFFIC_SIGN
            && match state {
                sim::world::LightState::Red => p[0] > 180 && p[1] < 90,
                sim::world::LightState::Green => p[1] > 150 && p[0] < 120,
                sim::world::LightState::Yellow => p[0] > 180 && p[1] > 140 && p[2] < 90,
            }
    });
    assert!(lit, "lamp colour of {state:?} not seen");
}

#[test]
fn curbs_line_the_roads_and_are_sidewalk_class() {
    let t = common::town01();
    let r = Renderer::new().unwrap();
    let scene = r.prepare(&t).unwrap();
    let curbs: Vec<_> = scene
        .boxes()
        .iter()
        .filter(|b| b.half[3] as u8 == class::ROAD_LINE)
        .collect();
    let length: f64 = curbs.iter().map(|b| 2.0 * b.half[0] as f64).sum();
    let roads: f64 = t
        .roads()
        .iter()
        .map(|r| sim::geom::Polyline::new(r.centre.clone()).length())
        .sum();
    // Both sides of every road, less the junction mouths.
    assert!(
        length > 1.4 * roads && length < 2.2 * roads,
        "{length:.0} m of curbs along {roads:.0} m of road"
    );
    for b in &curbs {
        assert!((2.0 * b.half[2] as f64 - CURB_HEIGHT_M).abs() < 1e-6);
        // Each stands on the sidewalk, beside the road.
        let c = glam::DVec2::new(b.centre[0] as f64, b.centre[1] as f64);
        assert!(!t.surface_at(c).is_road(), "curb centre {c} is on the road");
    }
}

#[test]
fn sunset_shadows_are_long_and_what_moves_casts_one() {
    let t = common::town01();
    let mut r = Renderer::new().unwrap();
    let scene = r.prepare(&t).unwrap();
    // The fixed boxes' shadows on the road: a few at noon, most of it at sunset.
    let map = scene.ground();
    let shade = |id: u8| {
        let lit = sunlit(
            map,
            scene.boxes(),
            glam::DVec3::from(weather(id).sun_direction()),
        );
        let road: Vec<usize> = (0..map.classes.len())
            .filter(|&i| map.classes[i] == class::ROAD)
            .collect();
        road.iter().filter(|&&i| lit[i] < LIT).count() as f64 / road.len() as f64
    };
    let (noon, sunset) = (shade(1), shade(8));
    assert!(
        noon > 0.01 && noon < 0.3,
        "noon: {noon:.2} of the road in shade"
    );
    assert!(sunset > 0.5, "sunset: {sunset:.2} of the road in shade");

    // The coarse shade-height map (what facades and cars are shaded by)
    // agrees with the ground's own shadows: shade above a cell exactly
    // where the ground is dark, but for cells the shadow's edge crosses.
    for id in [1u8, 8] {
        let sun = glam::DVec3::from(weather(id).sun_direction());
        let lit = sunlit(map, scene.boxes(), sun);
        let heights = shade_heights(map, scene.boxes(), sun);
        let (mut agree, mut n) = (0usize, 0usize);
        for i in (0..lit.len()).step_by(97) {
            let (x, y) = (
                (i % map.width as usize) as u32,
                (i / map.width as usize) as u32,
            );
            let dark = lit[i] < LIT;
            let shaded = heights.at(map.texel_centre(x, y)) > 0.0;
            agree += (dark == shaded) as usize;
            n += 1;
        }
        let share = agree as f64 / n as f64;
        assert!(
            share > 0.95,
            "weather {id}: shade heights agree on {share:.3}"
        );
    }

    // A parked car darkens the ground beside it at noon, and only its colour.
    let mut w = common::empty_world(&t);
    let lane = on_straight(&mut w, 20.0);
    let without = r.render(&scene, &w, &weather(1)).unwrap();
    w.add_parked_vehicle(lane, 30.0);
    let with = r.render(&scene, &w, &weather(1)).unwrap();
    let darker = (0..without.seg.len())
        .filter(|&i| {
            let ground = without.seg[i] == class::ROAD || without.seg[i] == class::ROAD_LINE;
            let sum = |img: &CameraImage| {
                img.rgb[3 * i..3 * i + 3]
                    .iter()
                    .map(|&v| v as u32)
                    .sum::<u32>()
            };
            ground && with.seg[i] == without.seg[i] && sum(&with) + 30 < sum(&without)
        })
        .count();
    assert!(darker > 40, "{darker} ground pixels in the car's shadow");
}

#[test]
fn same_scene_same_pixels_weather_changes_rgb_only() {
    let t = common::town01();
    let mut r = Renderer::new().unwrap();
    let scene = r.prepare(&t).unwrap();
    let mut w = World::new(Scenario {
        town: t.clone(),
        weather: 1,
        vehicles: 20,
        pedestrians: 50,
        seed: 3,
        ego: Some(10),
    })
    .unwrap();
    for _ in 0..30 {
        w.step(Control {
            throttle: 0.2,
            ..Control::default()
        });
    }
    let a = r.render(&scene, &w, &weather(1)).unwrap();
    let b = r.render(&scene, &w, &weather(1)).unwrap();
    assert_eq!(a, b);
    let mean_diff = |x: &CameraImage, y: &CameraImage| {
        x.rgb
            .iter()
            .zip(&y.rgb)
            .map(|(p, q)| (*p as f64 - *q as f64).abs())
            .sum::<f64>()
            / x.rgb.len() as f64
    };
    let mut looks = Vec::new();
    for id in [1, 3, 6, 8, 10, 14] {
        let img = r.render(&scene, &w, &weather(id)).unwrap();
        assert_eq!(
            img.seg, a.seg,
            "weather {id} must not change the segmentation"
        );
        looks.push((id, img));
    }
    for (i, (ia, x)) in looks.iter().enumerate() {
        for (ib, y) in &looks[i + 1..] {
            assert!(
                mean_diff(x, y) > 4.0,
                "weathers {ia} and {ib} look alike: {:.1}",
                mean_diff(x, y)
            );
        }
    }
}

/// Golden images (wgpu's practice): a committed frame, compared under a
/// tolerance, so an unintended change of the scene or the shading shows.
/// Regenerate with `SAMDRIVE_BLESS=1 cargo test -p sim --test render golden`.
#[test]
fn golden_frames() {
    let t = common::town01();
    let mut r = Renderer::new().unwrap();
    let scene = r.prepare(&t).unwrap();
    let mut w = common::empty_world(&t);
    on_straight(&mut w, 60.0);
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    for id in [1u8, 8, 13] {
        let img = r.render(&scene, &w, &weather(id)).unwrap();
        let rgb = image::RgbImage::from_raw(200, 88, img.rgb.clone()).unwrap();
        let seg = image::GrayImage::from_raw(200, 88, img.seg.clone()).unwrap();
        let (rp, sp) = (
            dir.join(format!("town01_w{id:02}_rgb.png")),
            dir.join(format!("town01_w{id:02}_seg.png")),
        );
        if std::env::var_os("SAMDRIVE_BLESS").is_some() {
            rgb.save(&rp).unwrap();
            seg.save(&sp).unwrap();
            continue;
        }
        let want_rgb = image::open(&rp).unwrap().to_rgb8();
        let want_seg = image::open(&sp).unwrap().to_luma8();
        let diff: f64 = rgb
            .as_raw()
            .iter()
            .zip(want_rgb.as_raw())
            .map(|(a, b)| (*a as f64 - *b as f64).abs())
            .sum::<f64>()
            / rgb.as_raw().len() as f64;
        assert!(
            diff < 3.0,
            "weather {id}: mean RGB difference {diff:.2} from {}",
            rp.display()
        );
        let same = seg
            .as_raw()
            .iter()
            .zip(want_seg.as_raw())
            .filter(|(a, b)| a == b)
            .count();
        assert!(
            same as f64 >= 0.995 * seg.as_raw().len() as f64,
            "weather {id}: {same} of {} class pixels match",
            seg.as_raw().len()
        );
    }
}
