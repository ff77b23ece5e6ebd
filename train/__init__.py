"""The repo's ``python -m train ...`` commands: thin forwards to :mod:`mjx_finger.train`.

This folder is not installed (only ``mjx_finger`` is); an installed package has the same
commands as ``mjx-finger train|study|keystroke-analysis`` and ``python -m mjx_finger.train``.
"""
