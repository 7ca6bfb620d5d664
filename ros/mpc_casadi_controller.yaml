# Parameters of the controller node (docs/ros2.md):
#   mpc-casadi-ros controller --ros-args --params-file ros/mpc_casadi_controller.yaml
# Names in Nav2's style where Nav2 has one; robot, controller and avoidance are a scenario
# file's sections, unchanged (mpc_casadi/sim/config.py documents every key, its unit and
# range). `mpc-casadi-ros params SCENARIO.yaml` writes this file for a scenario.
# Lists of numbers are written with decimal points: a ROS parameter list has one type.
mpc_casadi_controller:
  ros__parameters:
    use_sim_time: false
    controller_frequency: 5.0        # [Hz]; the MPC's tau is its inverse (0.2 s)
    odom_topic: odom                 # nav_msgs/Odometry: the axle pose, in the plan's frame
    scan_topic: scan                 # sensor_msgs/LaserScan (sensor-data QoS)
    plan_topic: plan                 # nav_msgs/Path
    plan_transient_local: true       # false for a volatile publisher (Nav2's planner_server)
    people_topic: ""                 # sensor_msgs/PointCloud2 of tracked people; "": our tracker
    cmd_vel_topic: cmd_vel
    enable_stamped_cmd_vel: false    # true: geometry_msgs/TwistStamped
    robot_base_frame: base_link
    odom_timeout: 0.5                # [s] older odometry: brake within the acceleration limit
    scan_timeout: 0.5                # [s] an older scan: the same
    desired_linear_vel: 0.36         # [m/s] speed the plan is timed at
    xy_goal_tolerance: 0.1           # [m]
    plan_mode: track                 # progress (the default): by progress; track: timed (anchor points need it); goals
    local_replan: false              # true: detours round people standing (needs plan_mode: progress; replan.* its settings)
    laser_pose: [0.0, 0.0, 0.0]      # [x m, y m, yaw rad] of the laser from the axle centre
    scan_noise_std: 0.02             # [m] range noise of the laser
    track_max_age: 3.0               # [s]
    robot:                           # thesis 5.4's wheelchair
      radius: 0.4
      wheel_radius: 0.36
      wheel_distance: 0.65
      epsilon: 0.2
      v_max: 0.55
      v_min: -0.55
      a_max: 0.5
      reverse_speed: 0.15
    controller:                      # thesis 5.5's tuning
      horizon: 20
      Q: 1.0
      R: 5.0
      S: 9.67
      slack_weight: 1.0e+9
      velocity_constraints: linear
      acceleration_constraints: true
      max_obstacle_constraints: 3
      solver: daqp
      backend: compiled
    avoidance:
      anchor_points: true
      position_constraints: plain
      safety_distance: 0.3
