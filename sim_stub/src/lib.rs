//! The simulator core: world, kinematics, lidar, episodes.
