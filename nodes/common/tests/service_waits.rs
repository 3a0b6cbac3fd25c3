//! `Client::wait_for_service` on a service that is already there, as the learner does
//! before every episode reset, must not keep memory: ros2-client registered two discovery
//! event senders per wait and dropped them only at the next discovery event, which a
//! steady graph never sends (patches/README.md, ros2-client fix 4). A counting allocator
//! measures the live heap around thousands of waits.

use std::{
    alloc::{GlobalAlloc, Layout, System},
    sync::atomic::{AtomicIsize, Ordering},
    time::Duration,
};

use pernav_msgs::{
    RosService,
    std_srvs::{Empty, EmptyRequest, EmptyResponse},
};
use pernav_node::{names::to_ros2_name, ros};
use ros2_client::{NodeName, NodeOptions, dds::ServiceMapping};

struct Counting;
static LIVE: AtomicIsize = AtomicIsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as isize, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size() as isize, Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LIVE.fetch_add(
            new_size as isize - layout.size() as isize,
            Ordering::Relaxed,
        );
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn waiting_for_a_present_service_keeps_no_memory() {
    let domain = 180 + (std::process::id() % 50) as u16;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let context = ros::context(domain).unwrap();
    let mut node = context
        .new_node(
            NodeName::new("/", "service_waits").unwrap(),
            NodeOptions::new().enable_rosout(false),
        )
        .unwrap();
    runtime.spawn(node.spinner().unwrap().spin());
    let name = to_ros2_name("/service_waits/reset").unwrap();
    let _server = node
        .create_server::<EmptyRequest, EmptyResponse>(
            ServiceMapping::Enhanced,
            &name,
            &Empty::type_name(),
            ros::SERVICE,
            ros::SERVICE,
        )
        .unwrap();
    let client = node
        .create_client::<EmptyRequest, EmptyResponse>(
            ServiceMapping::Enhanced,
            &name,
            &Empty::type_name(),
            ros::SERVICE,
            ros::SERVICE,
        )
        .unwrap();
    runtime.block_on(async {
        tokio::time::timeout(Duration::from_secs(20), client.wait_for_service(&node))
            .await
            .expect("the client matches its server");
        // Let discovery settle, then measure.
        tokio::time::sleep(Duration::from_secs(2)).await;
        for _ in 0..200 {
            client.wait_for_service(&node).await;
        }
        let before = LIVE.load(Ordering::Relaxed);
        for _ in 0..5000 {
            client.wait_for_service(&node).await;
        }
        let grown = LIVE.load(Ordering::Relaxed) - before;
        // Unfixed: two senders and their channels per wait, about 7 MB here.
        assert!(
            grown < 1 << 20,
            "5000 waits kept {grown} bytes of heap (about {} per wait)",
            grown / 5000
        );
    });
}
