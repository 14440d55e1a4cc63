"""Where a dance plays: ``base`` (the Backend protocol), ``sim`` (MuJoCo), ``dynamixel`` (the SDK),
``vbus`` (the virtual Dynamixel bus), ``record`` and ``render`` (telemetry and video of a run).

Import the backend you need: this package imports none of them, so that ``play --port`` never
loads MuJoCo and ``play --sim`` never loads the Dynamixel SDK.
"""
