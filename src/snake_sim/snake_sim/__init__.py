"""snake_sim package of the wheeled snake suite."""
