"""Where to drive: the global route planner and the driving-purpose selector.

Both the expert and the closed-loop harness need them; neither the learned policy nor the
simulator does. Built on :mod:`cildrive.sim`'s road graph.
"""
