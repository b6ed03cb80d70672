"""The built-in methods, registered as default plugins through ``register_methods``."""
