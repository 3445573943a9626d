"""The ``binpick`` command line: the composition root over scenes, sim, tree and vision.

Importing it registers the Gymnasium env ids (``sim.registration``): ``import binpick`` then
``gymnasium.make("binpick/BinPick-v0")``, or ``gymnasium.make("binpick:binpick/BinPick-v0")``.
"""

from sim.registration import register as _register

__version__ = "0.1.0"

_register()
