"""Dynamixel servos over Protocol 2.0: the hardware backend of ``robodance play --port``.

Modules, data flow upstream first: :mod:`.protocol` (packets, CRC, stuffing; no I/O),
:mod:`.tables` (control tables as data, one TOML per model), :mod:`.units` (rad <-> ticks, the
one home of the formula), :mod:`.common` (servo IDs in messages, the port's latency timer),
:mod:`.bus` (typed wrapper over ``dynamixel_sdk``: retries, sync/fast reads, errors),
:mod:`.group` (the robot's servos on one bus: group reads, decoding, verified writes),
:mod:`.backend` (:class:`DynamixelBackend`, the play loop's ``Backend``: the safety sequence),
:mod:`.scan`, :mod:`.doctor`, :mod:`.calibration`. No module imports one listed after it.

Importing this package does not import ``dynamixel_sdk``; :mod:`.bus` does, on first use.
"""
