"""Training a policy: configs, frame loading, the training loop, run folders, DDP.

``docs/training.md`` lists every config key and the run folder's files.
"""
