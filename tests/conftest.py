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


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)
