use driftsweep::episode::*;
use driftsweep::profile::Profile;
use driftsweep::scene::Scene;
use driftsweep::sensors::SensorModel;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scene = Scene::from_json(&std::fs::read_to_string(&args[1]).unwrap(), &args[1]).unwrap();
    let prof = Profile::preset(&args[2]).unwrap();
    let lo: usize = args[3].parse().unwrap();
    let hi: usize = args[4].parse().unwrap();
    for mode in [PlanningMode::Local, PlanningMode::Global] {
        eprintln!("=== {mode:?}"); let ep = run(&scene, &prof, &SensorModel::default(), &EpisodeConfig { mode, frame_limit: hi, ..Default::default() }, EpisodeSeed::default()).unwrap();
        for r in &ep.records[lo..hi] {
            println!("{:?} {} s_ref {:.12} v {:.12} init_vx {:.12} | lane {} {:?} T {:.15} ev {:.15} cost {:.9} | {:?}", mode, r.frame, r.s_ref, r.truth.twist.vx, r.init.twist.vx, r.lane_id, r.mode, r.horizon_s, r.end_value, r.cost,
              r.lane_bests.iter().map(|b| b.map(|b| (b.mode, (b.costs.total*1e6).round()/1e6, b.costs.horizon_s))).collect::<Vec<_>>());
        }
    }
}
