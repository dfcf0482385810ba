"""The simulation room: the loop thread that owns the physics, its snapshots and settings, the
requests it accepts, pacing, history, timeline, replay, compare, presets, hands and network edits.
Rule: nothing here imports viser.
"""
