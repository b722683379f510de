"""snake_msgs_py package of the wheeled snake suite."""
