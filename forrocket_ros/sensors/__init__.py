"""Simulated sensors: IMU, barometer, GNSS, magnetometer (no rclpy; see ``suite``)."""
from forrocket_ros.sensors.config import SensorsConfig
from forrocket_ros.sensors.samples import BaroSample, GnssSample, ImuSample, MagSample
from forrocket_ros.sensors.suite import SensorSuite

__all__ = ['BaroSample', 'GnssSample', 'ImuSample', 'MagSample', 'SensorsConfig',
           'SensorSuite']
