use driftsweep::episode::*;
use driftsweep::profile::Profile;
use driftsweep::scene::Scene;
use driftsweep::sensors::SensorModel;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scene = Scene::from_json(&std::fs::read_to_string(&args[1]).unwrap(), &args[1]).unwrap();
    let prof = Profile::preset(&args[2]).unwrap();
    let ep = run(&scene, &prof, &SensorModel::default(), &EpisodeConfig::default(), EpisodeSeed::default()).unwrap();
    let (mut gen, mut ev, mut col, mut pr, mut fast, mut acc) = (0, 0, 0, 0, 0, 0);
    for r in &ep.records { for c in &r.lane_counts { gen += c.generated; ev += c.evaluated; col += c.collision; pr += c.pruned; fast += c.too_fast; acc += c.too_much_accel; } }
    println!("frames {} generated {gen} evaluated {ev} collision {col} pruned {pr} too_fast {fast} accel {acc}", ep.frames);
}
