"""vsrun.robot: the arm's kinematics (Pinocchio, from the MJCF MuJoCo simulates), its velocity interface
and a free-flying camera with the same interface. Case-study IK: ``python -m vsrun.sim.ik``."""

from vsrun.robot.camera_robot import CameraRobot
from vsrun.robot.limits import enforce_position_limits, scale_to_speed_limits
from vsrun.robot.model import RobotModel, load_robot, robot_spec

__all__ = [
    "RobotModel",
    "load_robot",
    "robot_spec",
    "CameraRobot",
    "scale_to_speed_limits",
    "enforce_position_limits",
]
