# Parameters of a flexdisassembly ROS 2 cell (a --params-file for `flexdis ros2 cell|sim|controller`).
# Written by flexdisassembly.ros2.params.yaml_text(); ranges and live/between-extractions in
# docs/deployment.md. Command-line flags win over this file. The controller's policy has no
# default: give it with --policy (or add `policy: ...` below).
/**/flexdis_controller:
  ros__parameters:
    force_limit: 600.0  # [0, 10000] N, live
    control_rate: 20.0  # [0.1, 1000] Hz, live
    watchdog_timeout: 0.25  # [0.01, 10] s, live
    step_size: 0.05  # [0.001, 0.1] m, idle
    horizon: 50  # [1, 10000] targets, idle
    phi_deg: .nan  # NaN (not given) or [-90, 90] deg, idle
    grasp_point: [0.6, 0.0, 0.5]  # 3 finite numbers, m, idle
    frame_id: 'world'  # not empty, idle
    wait_for_ack: true  # bool, idle
/**/flexdis_sim:
  ros__parameters:
    scenario: 'S'
    robot: false
    seed: 1000000
    sensor_rate: 100.0
