//! The obstacles as the planner perceives them in its frame (planner-spec 7.2), kept from lane
//! to lane and frame to frame: an obstacle whose pose and prediction did not change since the
//! previous lane is not transformed again (every obstacle under `once_per_frame`, a standing one
//! under the published `per_lane` re-prediction), the buffers are reused instead of allocated
//! per lane, and the ego frame's sine and cosine are taken once per obstacle, not per pose.

use super::PlanningMode;
use crate::geometry::{BoxShape, LocalFrame, Pose2};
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
            self.stale.fill(true);
        }
        for (entry, &i) in self.perceived.iter_mut().zip(&self.of) {
            if self.stale.get(i).copied().unwrap_or(true) {
                perceive_into(entry, &obstacles[i], ego, t_s, mode, leader_speed);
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

/// Writes obstacle `ob` as perceived from `ego` at `t_s` into `entry`, reusing its buffers.
fn perceive_into(
    entry: &mut PerceivedObstacle,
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
            entry
                .boxes
                .extend(ob.predicted.iter().map(|p| shape.place(&frame.to_local(p))));
        }
        PlanningMode::Global => {
            entry.pose = ob.pose;
            ob.predicted_boxes_into(&mut entry.boxes);
        }
    }
}
