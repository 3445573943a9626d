"""The ``binpick`` command line: the composition root over scenes, sim, tree and vision."""

__version__ = "0.1.0"
