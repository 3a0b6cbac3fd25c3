#![no_main]
//! Arbitrary bytes into the nav_msgs::OccupancyGrid decoder: errors are fine, panics are bugs.
use libfuzzer_sys::fuzz_target;
use pernav_msgs::cdr;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = cdr::decode::<pernav_msgs::nav_msgs::OccupancyGrid>(data) {
        cdr::encode(&m).expect("a decoded message encodes again");
    }
});
