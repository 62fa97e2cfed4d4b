import os
import sys
from pathlib import Path

import pytest
from hypothesis import settings

# Deterministic suite: the "ci" profile replays a fixed set of examples (derandomize, no
# example database), everywhere, unless HYPOTHESIS_PROFILE names another profile
# ("explore": random examples, to hunt for new counterexamples locally).
settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

sys.path.insert(0, str(Path(__file__).parent))

from railtrack.track.parameters import load_parameters  # noqa: E402


@pytest.fixture(scope="session")
def params():
    return load_parameters()


@pytest.fixture
def changed_params(tmp_path, params):
    """A copy of ``models/`` with another speed: every precomputed document is stale.

    Returns ``(models folder, parameters read from it)``.
    """
    import shutil
    models = tmp_path / "models"
    shutil.copytree(Path(params.source).parent, models)
    text = (models / "uic60_cfr.toml").read_text().replace("speed_kmh = 160.0",
                                                           "speed_kmh = 120.0")
    (models / "uic60_cfr.toml").write_text(text)
    return models, load_parameters(models / "uic60_cfr.toml", causal=False)
