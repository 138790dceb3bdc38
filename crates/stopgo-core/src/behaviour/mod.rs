//! How humans drive: car-following models (one file each behind
//! [`car_following::CarFollowing`]), lane-changing models (one file each behind
//! [`lane_change::LaneChanging`]) and driver noise.

pub mod car_following;
pub mod lane_change;
pub mod noise;
