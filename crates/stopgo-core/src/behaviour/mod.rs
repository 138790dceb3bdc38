//! How humans drive: car-following models (one file each behind
//! [`car_following::CarFollowing`]) and driver noise.

pub mod car_following;
pub mod noise;
