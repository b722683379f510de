"""snake_controller package of the wheeled snake suite."""
