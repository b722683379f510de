"""An example controller plugin of the wheeled snake suite (docs/plugins.md)."""
