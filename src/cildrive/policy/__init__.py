"""The learned policy: steering classes, the branched network, checkpoints, the runtime.

Nothing here imports the simulator (:mod:`cildrive.sim`): only the collector and the
evaluator put a driver into a simulator.
"""
