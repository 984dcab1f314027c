use driftsweep::episode::*;
use driftsweep::profile::Profile;
use driftsweep::scene::Scene;
use driftsweep::sensors::SensorModel;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = &args[1];
    let scene = Scene::from_json(&std::fs::read_to_string(path).unwrap(), path).unwrap();
    let prof = Profile::preset(args.get(2).map(|s| s.as_str()).unwrap_or("reference")).unwrap();
    let ep = run(&scene, &prof, &SensorModel::default(), &EpisodeConfig::default(), EpisodeSeed::default()).unwrap();
    println!("outcome {:?} frames {} end {}", ep.outcome, ep.frames, ep.end_time);
    for r in &ep.records {
        println!("{},{:.9},{:.9},{:.9},{:.9},{:.9},{},{},{:.9},{:?},{:.6}", r.frame, r.t, r.truth.pose.x, r.truth.pose.y, r.truth.pose.yaw, r.truth.twist.vx, r.lane_id, r.mode.label(), r.cost, r.lane_bests.iter().map(|b| b.map(|b| b.costs.total)).collect::<Vec<_>>(), r.min_gap);
    }
}
#[allow(dead_code)]
fn counts() {}
