"""The command line, one module per group of commands (``cildrive --help``).

The top layer: it may import every layer below, and it alone imports inside functions,
so that ``cildrive --help`` stays quick.
"""
