"""Learning on the wheeled snake (no ROS): the Gymnasium environment and its layouts."""
