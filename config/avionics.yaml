# Parameters of the example `avionics` node (barometer-only apogee detection; see
# forrocket_ros/ros/avionics.py, forrocket_ros/avionics/detector.py and docs/NODE.md):
#   ros2 run forrocket_ros avionics --ros-args --params-file config/avionics.yaml
/**:                         # any node name and namespace (launch namespace:=, -r __ns:=)
  ros__parameters:
    use_sim_time: true        # log with simulation time (the logic itself uses the stamps)
    drogue_canopy: drogue     # sent on cmd/deploy at apogee
    main_canopy: main         # sent on cmd/deploy at main_altitude
    main_altitude: 300.0      # [m above the pad]
    launch_altitude: 20.0     # [m] filtered height that declares launch
    lockout_time: 2.0         # [s] no apogee decision after launch
    lockout_speed: 150.0      # [m/s] apogee locked while the speed estimate is above this
    lockout_hold: 4.0         # [s] ... and this long after
    descent_speed: 0.5        # [m/s] apogee: filtered vertical speed below -this
    descending_samples: 8     # consecutive samples confirming apogee
    main_samples: 5           # consecutive samples confirming the main height
    ground_samples: 50        # pad readings averaged for the ground reference
    ground_delay: 100         # newest pad readings left out of it
    process_noise: 200.0      # [m^2/s^3] Kalman white-acceleration density
    pressure_noise: 1.5       # [Pa] when the message variance is 0
    backup_time: 32.0         # [s] after launch: drogue by timer if no apogee (0 = off);
                              # the bundled rocket's apogee is at ~28 s
    main_backup_time: 0.0     # [s] after the drogue: main by timer (0 = off)
