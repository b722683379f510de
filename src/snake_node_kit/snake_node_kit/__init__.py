"""snake_node_kit package of the wheeled snake suite."""
