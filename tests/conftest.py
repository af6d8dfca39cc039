import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _load_example(name: str, folder: str = "examples"):
    """Import a script from examples/ (or another folder) by file name: not a package."""
    spec = importlib.util.spec_from_file_location(f"{folder.replace('/', '_')}_{name}",
                                                  ROOT / folder / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def never_at():
    """The user-defined qualifier of the docs (examples/never_at.py), registered."""
    import normrl

    qualifier = _load_example("never_at").NEVER_AT
    normrl.register_qualifier(qualifier, replace=True)
    return qualifier


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT
