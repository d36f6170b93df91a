"""oslkit's first-party plugins. Each module is an entry point of the ``oslkit`` group, found
the same way as a third-party plugin."""
