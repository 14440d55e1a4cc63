"""``robodance live``: the robot improvises for as long as the music plays, every move checked ahead.

Pose frames stream from the generator (:mod:`robodance.live.feed`), are retargeted causally
(:mod:`robodance.live.retarget`), tracked within the servos' limits and checked in a look-ahead
window (:mod:`robodance.live.source`) and played by the one play loop (:func:`robodance.play.play`)
through a :class:`~robodance.play.DanceSource`, so its ramp, clamp, rate limit, stop policy and
telemetry are the same as for every other dance. Steering: :mod:`robodance.live.control`; a whole
run: :mod:`robodance.live.session`. ``docs/live.md`` explains the pipeline.
"""
