import os
import sys
from pathlib import Path

import pytest
from hypothesis import settings

# CI replays a fixed set of examples (no flaky reds); locally hypothesis explores
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

sys.path.insert(0, str(Path(__file__).parent))

from railtrack.track import load_parameters  # noqa: E402


@pytest.fixture(scope="session")
def params():
    return load_parameters()
