//! Planner and episode benchmarks (single thread): the first planning frame of two_lanes
//! (including scene set-up) and whole noise-free episodes with both profiles. The published
//! implementation needs a median 6.5–7.1 s for the whole two_lanes episode on this kind of
//! machine (g++ -O3, one thread); run `cargo bench --bench planner` and compare.

use criterion::{criterion_group, criterion_main, Criterion};
use driftsweep::episode::{run, EpisodeConfig, EpisodeSeed};
use driftsweep::profile::Profile;
use driftsweep::scene::Scene;
use driftsweep::sensors::SensorModel;
use std::hint::black_box;
use std::time::Duration;

fn scene(name: &str) -> Scene {
    let path = format!("{}/sweeps/scenes/{name}.json", env!("CARGO_MANIFEST_DIR"));
    Scene::from_json(&std::fs::read_to_string(&path).expect("scene file"), &path).expect("valid scene")
}

fn bench(c: &mut Criterion) {
    let none = SensorModel::default();
    let two_lanes = scene("two_lanes");
    let reference = Profile::reference();
    let first = EpisodeConfig {
        frame_limit: 1,
        ..Default::default()
    };
    c.bench_function("two_lanes_reference_first_frame", |b| {
        b.iter(|| run(black_box(&two_lanes), &reference, &none, &first, EpisodeSeed::default()).expect("runs"))
    });
    let mut group = c.benchmark_group("episode");
    group.sample_size(20).measurement_time(Duration::from_secs(8));
    for (scene_name, profile) in [
        ("two_lanes", "reference"),
        ("two_lanes", "clean"),
        ("paper_stop", "reference"),
        ("paper_stop", "clean"),
    ] {
        let s = scene(scene_name);
        let p = Profile::preset(profile).expect("preset");
        group.bench_function(format!("{scene_name}_{profile}_noise_free"), |b| {
            b.iter(|| {
                run(
                    black_box(&s),
                    &p,
                    &none,
                    &EpisodeConfig::default(),
                    EpisodeSeed::default(),
                )
                .expect("runs")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
