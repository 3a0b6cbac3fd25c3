#![no_main]
//! Arbitrary text as a world file: parsed, validated and built (geometry and occupancy
//! grid), then an episode drawn, a command stepped and a scan taken, as sim_stub does
//! with its world at start-up.
use libfuzzer_sys::fuzz_target;
use sim_stub::{Simulator, Velocity, World, WorldSpec};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(spec) = WorldSpec::from_yaml(text, "fuzz.yaml") else {
        return;
    };
    let Ok(world) = World::new(spec) else {
        return;
    };
    let Ok(mut sim) = Simulator::new(world, 7, 50.0) else {
        return;
    };
    if sim.reset_episode_random(Some(1)).is_ok() {
        let _ = sim.set_command(Velocity { linear: 0.2, angular: 1.0 });
        let _ = sim.step(0.25);
        let _ = sim.scan();
    }
});
