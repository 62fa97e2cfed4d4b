import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from railtrack.track import load_parameters  # noqa: E402


@pytest.fixture(scope="session")
def params():
    return load_parameters()
