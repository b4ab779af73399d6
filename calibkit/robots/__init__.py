"""Built-in robots, registered by name (see :mod:`calibkit.robots.registry`)."""
