//! Whether the lamp of the light that governs a lane is in the camera's
//! 200×88 view when the car stands before that lane's stop line, for every
//! light of a town, by the front bumper's distance to the line.
//!
//! `cargo run --release -p sim --example light_visibility -- Town01`

use sim::camera::CameraSpec;
use sim::geom::dir_of;
use sim::town::Town;
use sim::world::CarSpec;

fn main() -> anyhow::Result<()> {
    let name = std::env::args().nth(1).unwrap_or_else(|| "Town01".into());
    let town = Town::load(sim::assets::town_path(&name))?;
    let cam = CameraSpec::default();
    let half = CarSpec::default().size.0 / 2.0;
    let gaps: Vec<f64> = (0..=16).map(|g| g as f64).collect();
    let mut visible = vec![0usize; gaps.len()];
    let mut others = vec![0usize; gaps.len()];
    let mut pole = vec![0.0f64; gaps.len()];
    let (w, h) = (cam.out.0 as f64, cam.out.1 as f64);
    for l in town.lights() {
        let lane = town.lane(l.approach);
        let len = lane.length();
        for (k, &gap) in gaps.iter().enumerate() {
            let s = len - gap - half;
            if s < 0.0 {
                continue;
            }
            let pos = lane.line.point_at(s);
            let yaw = sim::geom::yaw_of(lane.line.direction_at(s));
            let pose = cam.pose(pos, yaw);
            pole[k] += (l.pos - pos).length();
            // The lamps span 3.55 (green) to 4.05 m (red); all three in view.
            let seen = |o: &sim::town::Light| {
                let lamp = o.pos + dir_of(o.yaw) * 0.25;
                [3.55, 3.8, 4.05].iter().all(|&z| {
                    cam.project(&pose, glam::DVec3::new(lamp.x, lamp.y, z))
                        .is_some_and(|p| p.x >= 0.0 && p.x < w && p.y >= 0.0 && p.y < h)
                })
            };
            visible[k] += seen(l) as usize;
            others[k] += town.lights_of(l.junction).any(|o| o.id != l.id && seen(o)) as usize;
        }
    }
    let n = town.lights().len();
    println!("{name}: {n} lights; front bumper to stop line → lamps in view");
    for (k, g) in gaps.iter().enumerate() {
        println!(
            "  {g:>4.1} m: its own {:>3.0} %, another of the junction {:>3.0} %; car centre to pole {:.1} m on average",
            100.0 * visible[k] as f64 / n as f64,
            100.0 * others[k] as f64 / n as f64,
            pole[k] / n as f64
        );
    }
    Ok(())
}
