"""The hand: fingers side by side on a palm, each MCP with flexion and ab/adduction.

Modules: :mod:`finger_geometry` (one finger's geometry and MjSpec code, shared with
``models/build_finger.py``), :mod:`builder` (``models/hand.xml``), :mod:`model` (``load_hand``
with options, the keys), :mod:`couplings` (juncturae, shared flexor, couple across fingers),
:mod:`sim` (MJX and C rollouts), :mod:`tasks` (press one key, keep the neighbour's up),
:mod:`bound` (the juncturae's static bound), :mod:`evidence` (a study's replayable files),
:mod:`training` and :mod:`training_cli` (the trainer's controllers on the task, several starts:
``python -m train hand-press``), :mod:`render` (videos).  ``docs/hand.md``.
"""
