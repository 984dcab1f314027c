//! The obstacles as the planner perceives them in its frame (planner-spec 7.2), kept from lane
//! to lane and frame to frame: an obstacle whose pose and prediction did not change since the
//! previous lane is not transformed again (every obstacle under `once_per_frame`, a standing one
//! under the published `per_lane` re-prediction), the buffers are reused instead of allocated
//! per lane, the ego frame's sine and cosine are taken once per obstacle, not per pose, and a
//! box's heading's sine and cosine are kept for the next perception of that box at the same
//! heading bits (a re-predicted obstacle keeps its headings).

use super::PlanningMode;
use crate::geometry::{BoxShape, LocalFrame, Pose2, Turn};
use crate::planner::PerceivedObstacle;
use crate::profile::LeaderSpeed;
use crate::scene::Obstacle;

/// The perceived active obstacles and which of them must be perceived again.
#[derive(Default)]
pub(super) struct Perception {
    /// One entry per active obstacle, in obstacle order.
    perceived: Vec<PerceivedObstacle>,
    /// The obstacle index of each entry of `perceived`.
    of: Vec<usize>,
    /// Per obstacle: its pose or prediction changed since its entry was made.
    stale: Vec<bool>,
    /// Per entry of `perceived`, per box: the bits of its local heading and that heading's sine
    /// and cosine, so a box perceived again at the same heading (a re-predicted obstacle keeps
    /// its headings) does not take them again.
    turns: Vec<Vec<Turn>>,
}

impl Perception {
    /// Starts a frame of `n_obstacles` obstacles: the ego, the time and the obstacles moved, so
    /// every obstacle is perceived again.
    pub(super) fn new_frame(&mut self, n_obstacles: usize) {
        self.stale.clear();
        self.stale.resize(n_obstacles, true);
    }

    /// Obstacle `index` changed (its pose or prediction): perceive it again.
    pub(super) fn mark(&mut self, index: usize) {
        if let Some(s) = self.stale.get_mut(index) {
            *s = true;
        }
    }

    /// The active obstacles as perceived in the planning frame of an ego at `ego` (G) at time
    /// `t_s`: the entries of changed obstacles made again, the others kept.
    pub(super) fn update(
        &mut self,
        obstacles: &[Obstacle],
        ego: &Pose2,
        t_s: f64,
        mode: PlanningMode,
        leader_speed: LeaderSpeed,
    ) -> &[PerceivedObstacle] {
        let active = obstacles.iter().enumerate().filter(|(_, o)| o.active).map(|(i, _)| i);
        if !active.clone().eq(self.of.iter().copied()) {
            self.of.clear();
            self.of.extend(active);
            self.perceived.resize_with(self.of.len(), empty);
            self.turns.resize_with(self.of.len(), Vec::new);
            for turns in &mut self.turns {
                turns.clear();
            }
            self.stale.fill(true);
        }
        for ((entry, turns), &i) in self.perceived.iter_mut().zip(&mut self.turns).zip(&self.of) {
            if self.stale.get(i).copied().unwrap_or(true) {
                perceive_into(entry, turns, &obstacles[i], ego, t_s, mode, leader_speed);
            }
        }
        self.stale.fill(false);
        &self.perceived
    }
}

fn empty() -> PerceivedObstacle {
    PerceivedObstacle {
        lane_ids: Vec::new(),
        pose: Pose2::default(),
        following_speed: 0.0,
        boxes: Vec::new(),
    }
}

/// Writes obstacle `ob` as perceived from `ego` at `t_s` into `entry`, reusing its buffers and
/// the sines and cosines in `turns` of its boxes' headings where they repeat bit for bit.
fn perceive_into(
    entry: &mut PerceivedObstacle,
    turns: &mut Vec<Turn>,
    ob: &Obstacle,
    ego: &Pose2,
    t_s: f64,
    mode: PlanningMode,
    leader_speed: LeaderSpeed,
) {
    entry.lane_ids.clone_from(&ob.lane_ids);
    entry.following_speed = match leader_speed {
        LeaderSpeed::InitialTwist => ob.initial_twist.vx,
        LeaderSpeed::TableAtTime => ob.speed.speed_at(t_s),
    };
    match mode {
        PlanningMode::Local => {
            let frame = LocalFrame::new(ego);
            entry.pose = frame.to_local(&ob.pose);
            let shape = BoxShape::new(ob.size, ob.clearance);
            entry.boxes.clear();
            turns.truncate(ob.predicted.len());
            for (k, p) in ob.predicted.iter().enumerate() {
                let local = frame.to_local(p);
                let turn = Turn::reuse(turns.get(k).copied(), local.yaw);
                match turns.get_mut(k) {
                    Some(slot) => *slot = turn,
                    None => turns.push(turn),
                }
                entry.boxes.push(shape.place_rotated(&local, turn.sin, turn.cos));
            }
        }
        PlanningMode::Global => {
            entry.pose = ob.pose;
            ob.predicted_boxes_into(&mut entry.boxes);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::BoxSize;
    use crate::road::Twist;
    use crate::scene::SpeedTable;

    fn obstacle(predicted: Vec<Pose2>) -> Obstacle {
        Obstacle {
            size: BoxSize {
                length: 4.5,
                width: 1.9,
            },
            clearance: 0.3,
            pose: predicted.first().copied().unwrap_or_default(),
            initial_twist: Twist::default(),
            lane_ids: vec![0],
            speed: SpeedTable::new(&[[0.0, 5.0]]),
            predicted,
            active: true,
            lateral: None,
            predicted_from: None,
            line_points: Default::default(),
        }
    }

    /// Boxes perceived again (kept, changed and new headings, longer and shorter predictions,
    /// NaN) are bit for bit the published `place` of the pose in the ego frame.
    #[test]
    fn kept_sines_place_the_published_boxes_issue15() {
        let ego = Pose2::new(3.0, -1.5, 0.37);
        let frame = LocalFrame::new(&ego);
        let mut perception = Perception::default();
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut poses: Vec<Pose2> = Vec::new();
        for round in 0..200 {
            let n = 1 + (next() * 12.0) as usize;
            poses.resize(n, Pose2::default());
            for p in &mut poses {
                p.x = 100.0 * next() - 20.0;
                p.y = 10.0 * next() - 5.0;
                if next() < 0.4 {
                    p.yaw = 6.0 * next() - 3.0;
                }
            }
            if round % 17 == 3 {
                poses[0].yaw = f64::NAN;
            }
            let mut obstacles = vec![obstacle(poses.clone())];
            perception.new_frame(1);
            perception.mark(0);
            let perceived = perception.update(&obstacles, &ego, 0.0, PlanningMode::Local, LeaderSpeed::TableAtTime);
            let shape = BoxShape::new(obstacles[0].size, obstacles[0].clearance);
            let expected: Vec<_> = poses.iter().map(|p| shape.place(&frame.to_local(p))).collect();
            assert_eq!(perceived[0].boxes.len(), expected.len());
            for (got, want) in perceived[0].boxes.iter().zip(&expected) {
                assert_eq!(format!("{got:?}"), format!("{want:?}"));
            }
            obstacles.clear();
        }
    }
}
