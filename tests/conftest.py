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


# The longest files, longest first (measured on the 2-core machine). pytest-xdist's
# `--dist loadfile` hands whole files to the next free worker in collection order (with
# `--no-loadscope-reorder`, which keeps that order); a long file handed out last keeps one
# worker busy while the other idles, so these go first. Other files keep their order after.
LONGEST_FIRST = (
    "test_doc_blocks.py",
    "envs/test_store_examples.py",
    "test_readme.py",
    "envs/test_planner_optimal.py",
    "envs/test_wrappers.py",
    "envs/test_rays.py",
    "train/test_market_learning.py",
    "train/test_ippo.py",
    "experiments/test_report_exp5.py",
    "experiments/test_reproduce.py",
    "train/test_store_training.py",
    "test_bench.py",
)


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}

    def file_rank(item):
        path = Path(str(item.path))
        inside = path.relative_to(ROOT / "tests").as_posix() if path.is_relative_to(
            ROOT / "tests") else path.name
        return rank.get(inside, len(rank))

    items.sort(key=file_rank)  # stable: a file's tests, and the other files, keep their order
