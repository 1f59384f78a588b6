"""
Design studies: closed-loop sweeps of geometry, terrain and controller settings (no rclpy).

:mod:`.study` says which points a study has and each one's key, :mod:`.trial` runs and
scores one point, :mod:`.store` keeps the results across interruptions, :mod:`.backends`
runs points in local processes or on a Ray cluster, :mod:`.plots` draws them and
:mod:`.cli` is the ``design`` executable.
"""
