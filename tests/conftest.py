import json
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def parts_reference():
    return json.loads((DATA / "parts_reference.json").read_text())


@pytest.fixture(scope="session")
def holed_block():
    from scenes.library import load_part

    return load_part("holed_block")


@pytest.fixture(scope="session")
def default_trees():
    """``name -> tree``: each built-in part's tree for the default rig from 8 observations per
    attitude (what binpick.accuracy's set compiles), compiled once per session on first use."""
    from scenes.library import load_part
    from scenes.recipe import RigSpec
    from tree.apparent import Sensor
    from tree.compile import compile_tree

    class Trees(dict):
        def __missing__(self, name):
            from binpick.accuracy import TREE_SAMPLES

            self[name] = compile_tree(load_part(name), Sensor.from_rig(RigSpec()), samples=TREE_SAMPLES)
            return self[name]

    return Trees()


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)
