# sim_stub parameters (ROS 2 style). Use with `sim_stub --params params/sim_stub.yaml` or
# `--ros-args --params-file params/sim_stub.yaml`.
sim_stub:
  ros__parameters:
    world: paper              # shipped name (empty, corridor, paper, deadzones) or a YAML path
    mode: realtime            # realtime | lockstep
    seed: 0
    physics_rate: 50.0        # Hz
    scan_rate: 10.0           # Hz, realtime mode
    odom_rate: 30.0           # Hz, realtime mode
    control_period: 0.1       # s of sim time per /cmd_vel, lockstep mode
    service_mapping: enhanced # enhanced (rmw_fastrtps) | cyclone (rmw_cyclonedds)
    odom_frame: odom
    base_frame: base_footprint
    scan_frame: base_scan
