"""
Example recovery avionics: barometer-only apogee detection, drogue at apogee, main below.

``ros2 run forrocket_ros avionics`` subscribes to ``baro/pressure`` (sensor-data QoS) and
publishes the canopy names on ``cmd/deploy`` (what the ``sim`` node obeys). It reads only the
barometer, never the truth topics. ``config/avionics.yaml`` holds the parameters.

The decision logic is :class:`forrocket_ros.avionics.detector.ApogeeDetector` (no ROS; its
docstring says how it works).
"""
from dataclasses import fields

from forrocket_ros.avionics.detector import ApogeeDetector, AvionicsConfig


# ====================================================================== the ROS node

def _node_class():
    """Build the rclpy node class (rclpy imported only when the node is used)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    from rclpy.node import Node
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,
                           qos_profile_sensor_data, ReliabilityPolicy)
    from sensor_msgs.msg import FluidPressure
    from std_msgs.msg import String
    import json

    reliable = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE)
    events_qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
    docs = {
        'drogue_canopy': 'canopy name sent on cmd/deploy at apogee',
        'main_canopy': 'canopy name sent on cmd/deploy at main_altitude',
        'main_altitude': 'height above the pad for the main [m]',
        'launch_altitude': 'filtered height above the pad that declares launch [m]',
        'lockout_time': 'no apogee decision this long after launch [s]',
        'lockout_speed': 'apogee is locked out while the filtered upward speed is above '
                         'this [m/s]',
        'lockout_hold': '... and for this long after it last was [s]',
        'descent_speed': 'apogee needs the filtered vertical speed below -this [m/s]',
        'descending_samples': 'consecutive descending samples confirming apogee',
        'main_samples': 'consecutive samples below main_altitude confirming the main',
        'ground_samples': 'pad readings averaged for the ground reference',
        'ground_delay': 'newest pad readings left out of the ground reference',
        'process_noise': 'Kalman white-acceleration spectral density [m^2/s^3]',
        'pressure_noise': 'pressure sigma when the message variance is 0 [Pa]',
        'backup_time': 'fallback timer: deploy the drogue this long after launch if no apogee '
                       'was detected [s] (0 = off)',
        'main_backup_time': 'fallback timer: deploy the main this long after the drogue if '
                            'the main height was not confirmed [s] (0 = off)',
    }

    class AvionicsNode(Node):
        """Barometer-only recovery avionics: see the module docstring."""

        def __init__(self):
            super().__init__('avionics')
            defaults = AvionicsConfig()
            values = {}
            for f in fields(AvionicsConfig):
                default = getattr(defaults, f.name)
                d = ParameterDescriptor(description=docs[f.name], read_only=True)
                if isinstance(default, float):
                    d.floating_point_range = [FloatingPointRange(
                        from_value=0.0, to_value=1.0e6, step=0.0)]
                elif isinstance(default, int):
                    d.integer_range = [IntegerRange(from_value=1, to_value=100000, step=1)]
                values[f.name] = self.declare_parameter(f.name, default, d).value
            self.detector = ApogeeDetector(AvionicsConfig(**values))
            self.pub = self.create_publisher(String, 'cmd/deploy', reliable)
            self.create_subscription(FluidPressure, 'baro/pressure', self.on_pressure,
                                     qos_profile_sensor_data)
            self.create_subscription(String, 'events', self.on_event, events_qos)
            if self.get_parameter('use_sim_time').value:
                # the fallback timers also run without readings (a barometer that is off),
                # on the simulation clock the stamps use (never on wall time)
                self.create_timer(0.1, self.on_tick)
            self._last_state = self.detector.state
            self.get_logger().info(
                f'armed on the pad: drogue {values["drogue_canopy"]!r} at apogee, main '
                f'{values["main_canopy"]!r} at {values["main_altitude"]:g} m')

        def on_pressure(self, msg):
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            det = self.detector
            try:
                canopies = det.update(t, msg.fluid_pressure, msg.variance)
            except Exception as exc:   # noqa: BLE001: a bad reading must not stop us
                self.get_logger().warning(f'pressure {msg.fluid_pressure!r} ignored: {exc}')
                return
            if det.state != self._last_state:
                self.get_logger().info(
                    f'{self._last_state} -> {det.state} at t = {t:.2f} s, '
                    f'{det.height:.1f} m, {det.vertical_speed:.1f} m/s (baro)')
                self._last_state = det.state
            for name in canopies:
                by = det.main_by if name == det.config.main_canopy else det.apogee_by
                self.get_logger().info(f'commanding {name!r} at t = {t:.2f} s, '
                                       f'{det.height:.1f} m above the pad ({by})')
                self.pub.publish(String(data=name))

        def on_tick(self):
            t = self.get_clock().now().nanoseconds * 1e-9
            if t <= 0.0:
                return                  # no /clock yet
            for name in self.detector.tick(t):
                self.get_logger().info(f'commanding {name!r} at t = {t:.2f} s (timer, no '
                                       'reading)')
                self.pub.publish(String(data=name))
            self._last_state = self.detector.state

        def on_event(self, msg):
            try:
                record = json.loads(msg.data)
            except ValueError:
                return
            if record.get('event') == 'reset':
                self.detector.reset()
                self._last_state = self.detector.state
                self.get_logger().info('simulation reset: back on the pad, re-armed')

    return AvionicsNode


def main(args=None):
    """Run the avionics node until SIGINT/SIGTERM; return the exit code."""
    from forrocket_ros.ros.main import run_node
    return run_node(lambda: _node_class()(), ValueError, 'avionics: ', args=args)


if __name__ == '__main__':
    raise SystemExit(main())
