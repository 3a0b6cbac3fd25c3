#![no_main]
//! Arbitrary bytes into the tf2_msgs::TFMessage decoder: errors are fine, panics are bugs.
use libfuzzer_sys::fuzz_target;
use pernav_msgs::cdr;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = cdr::decode::<pernav_msgs::tf2_msgs::TFMessage>(data) {
        cdr::encode(&m).expect("a decoded message encodes again");
    }
});
