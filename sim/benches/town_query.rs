//! Point-query throughput on Town01: the surface/lane query every vehicle
//! makes every frame, and a full 10 cm footprint sample.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::DVec2;
use rand::{RngExt, SeedableRng};
use sim::Town;
use sim::geom::OrientedBox;

fn town() -> Town {
    Town::load(sim::assets::town_path("Town01")).expect("towns/Town01.ron loads")
}

fn queries(c: &mut Criterion) {
    let t = town();
    let (lo, hi) = t.bounds();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    // Half the points near roads (where queries are expensive), half anywhere.
    let near: Vec<DVec2> = (0..5_000)
        .map(|_| {
            let sp = &t.spawn_points()[rng.random_range(0..t.spawn_points().len())];
            sp.pos + DVec2::new(rng.random_range(-30.0..30.0), rng.random_range(-30.0..30.0))
        })
        .collect();
    let anywhere: Vec<DVec2> = (0..5_000)
        .map(|_| DVec2::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y)))
        .collect();
    let points: Vec<DVec2> = near.into_iter().chain(anywhere).collect();
    let mut g = c.benchmark_group("town01");
    g.throughput(Throughput::Elements(points.len() as u64));
    g.bench_function("surface_at", |b| {
        b.iter(|| {
            points
                .iter()
                .map(|p| t.surface_at(*p).is_road() as usize)
                .sum::<usize>()
        })
    });
    g.bench_function("lane_at", |b| {
        b.iter(|| {
            points
                .iter()
                .filter_map(|p| t.lane_at(*p))
                .map(|h| h.projection.s)
                .sum::<f64>()
        })
    });
    g.throughput(Throughput::Elements(1));
    let sp = &t.spawn_points()[10];
    let car = OrientedBox {
        centre: sp.pos,
        yaw: sp.yaw,
        half_extents: DVec2::new(2.25, 0.95),
    };
    g.bench_function("footprint_fractions", |b| {
        b.iter(|| t.footprint_fractions(&car))
    });
    g.finish();
}

criterion_group!(benches, queries);
criterion_main!(benches);
