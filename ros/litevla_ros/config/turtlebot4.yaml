# litevla-infer on a TurtleBot 4 (Jazzy): OAK-D preview stream, TwistStamped on /cmd_vel.
litevla_infer:
  ros__parameters:
    backend: gguf
    checkpoint: /home/ubuntu/litevla/runs/edge/tiny_sim
    instruction: drive to the red cylinder
    image_topic: /oakd/rgb/preview/image_raw
    compressed: false
    cmd_topic: /cmd_vel
    stamped: true
    control_rate_hz: 20.0
    # execution and max_actions: the policy's own (its policy.json) unless set here; a
    # max_actions that contradicts the policy is refused at start.
    # 0: derived at start from the warm-up query's latency (seconds on a Raspberry Pi 4);
    # a fixed value at or below that latency is refused at start. See docs/ros.md.
    stale_timeout_s: 0.0
    max_frame_age_s: 0.0
    enabled_at_start: true  # /litevla/enable (std_msgs/Bool, transient local) overrides
    max_frame_pixels: 8294400
    max_linear_mps: 0.3
    max_angular_radps: 1.0
    max_duration_s: 5.0
    threads: 4
litevla_capture:
  ros__parameters:
    dataset: /home/ubuntu/litevla/runs/data/robot
    instruction: drive to the red cylinder
    image_topic: /oakd/rgb/preview/image_raw
    cmd_topic: /cmd_vel
    stamped: true
litevla_sim_bridge:  # sim:=true stands in for the robot on the same topics
  ros__parameters:
    image_topic: /oakd/rgb/preview/image_raw
    cmd_topic: /cmd_vel
    stamped: true
