"""snake_tools package of the wheeled snake suite."""
