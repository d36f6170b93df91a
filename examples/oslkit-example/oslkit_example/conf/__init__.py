"""Hydra config files of oslkit-example, installed as package data.

The ``oslkit_example`` plugin registers this package (``pkg://oslkit_example.conf``) through
the ``register_config_dirs`` hook, so ``+experiment=gaussian_zigzag`` and ``policy=zigzag_wide``
work after ``pip install`` with no ``--config-dir``. Hydra reads a ``pkg://`` folder only when it
is a package, hence this file.
"""
