//! Bytes from the network never panic the decoder and never make it allocate what a
//! length prefix merely claims. A counting global allocator records the largest single
//! allocation while random and corrupted payloads of at most 4 KiB are decoded.

use std::{
    alloc::{GlobalAlloc, Layout, System},
    sync::atomic::{AtomicUsize, Ordering},
};

use pernav_msgs::{RosMessage, cdr};
use proptest::prelude::*;

struct Counting;
static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// serde pre-allocates at most 1 MiB for a claimed length (`size_hint::cautious`); anything
/// above that would mean a length prefix was trusted.
const ALLOCATION_BOUND: usize = 1 << 20;

/// Payloads that start with a valid CDR header most of the time, so decoding gets past it.
fn payload() -> impl Strategy<Value = Vec<u8>> {
    (any::<bool>(), prop::collection::vec(any::<u8>(), 0..4096)).prop_map(|(header, mut body)| {
        if header {
            let mut v = vec![0, 1, 0, 0];
            v.append(&mut body);
            v
        } else {
            body
        }
    })
}

/// Valid encodings of defaults with a few bytes overwritten by huge or random values, so
/// length prefixes claim up to 4 GiB.
fn corrupt<M: RosMessage>() -> impl Strategy<Value = Vec<u8>> {
    let base = cdr::encode(&M::default()).unwrap();
    let len = base.len();
    prop::collection::vec((0..len, prop_oneof![Just(0xffu8), any::<u8>()]), 1..6).prop_map(
        move |edits| {
            let mut v = base.clone();
            for (at, b) in edits {
                v[at] = b;
            }
            v
        },
    )
}

macro_rules! bad_input_tests {
    ($t:ty) => {{
        let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(512));
        runner
            .run(&payload(), |bytes| {
                let _ = cdr::decode::<$t>(&bytes);
                Ok(())
            })
            .unwrap();
        runner
            .run(&corrupt::<$t>(), |bytes| {
                if let Ok(m) = cdr::decode::<$t>(&bytes) {
                    // Whatever decodes must encode again.
                    cdr::encode(&m).unwrap();
                }
                Ok(())
            })
            .unwrap();
        let largest = LARGEST.load(Ordering::Relaxed);
        assert!(
            largest <= ALLOCATION_BOUND,
            "{}: an allocation of {largest} bytes",
            <$t as RosMessage>::ROS_TYPE
        );
    }};
}

#[test]
fn random_and_corrupted_payloads_are_errors_not_panics_or_huge_allocations() {
    pernav_msgs::for_each_message_type!(bad_input_tests);
}

#[test]
fn claimed_four_gib_sequence_in_a_short_payload_is_an_error() {
    use pernav_msgs::sensor_msgs::LaserScan;
    let scan = LaserScan {
        ranges: vec![1.0; 3],
        ..Default::default()
    };
    let mut bytes = cdr::encode(&scan).unwrap();
    let at = 4 + 8 + 8 + 7 * 4;
    assert_eq!(
        &bytes[at..at + 4],
        &3u32.to_le_bytes(),
        "ranges length prefix"
    );
    bytes[at..at + 4].copy_from_slice(&0xffff_fff0u32.to_le_bytes());
    LARGEST.store(0, Ordering::Relaxed);
    assert!(cdr::decode::<LaserScan>(&bytes).is_err());
    assert!(LARGEST.load(Ordering::Relaxed) <= ALLOCATION_BOUND);
}
