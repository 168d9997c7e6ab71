"""Tracking-metric engines: ``reference`` (the trackeval package, in memory) and ``fast`` (boatbench's own).

Both take a list of :class:`~boatbench.scoring.engine.base.TrackingSequence` and return the same
fields (DESIGN.md section 4) with equal values.
"""
