//! Frames per second of the world (physics + traffic + pedestrians, no
//! rendering) in dense Town01 with a driving ego.

use std::sync::Arc;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sim::world::{Control, Scenario, World};

fn step(c: &mut Criterion) {
    let town = Arc::new(
        sim::Town::load(sim::assets::town_path("Town01")).expect("towns/Town01.ron loads"),
    );
    let mut g = c.benchmark_group("world");
    g.sample_size(20);
    g.throughput(Throughput::Elements(1));
    for (name, ego) in [
        ("dense_town01_ego", Some(10)),
        ("dense_town01_no_ego", None),
    ] {
        let mut w = World::new(Scenario {
            town: town.clone(),
            weather: 1,
            vehicles: 100,
            pedestrians: 250,
            seed: 1,
            ego,
        })
        .unwrap();
        let drive = Control {
            throttle: 0.3,
            ..Control::default()
        };
        g.bench_function(name, |b| b.iter(|| w.step(drive).frame));
    }
    g.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
