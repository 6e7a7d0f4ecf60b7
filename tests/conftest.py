import os
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("forceinv", max_examples=60, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "forceinv"))


@pytest.fixture(scope="session")
def tracks_dir() -> Path:
    """The track files bundled with the package (TUMFTM centre and race lines)."""
    from forceinv.paths.circuits import data_folder

    return data_folder()
