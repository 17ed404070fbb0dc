import os

# The tests import `vmc` and `app` as installed (`pip install -e .` installs both).
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_sessionstart(session):
    """Compile the learning rule before any test runs. vmc.model.kernel caches its compiled code on disk,
    but on a fresh clone the first compile takes tens of seconds, which the app tests' learner
    processes must not pay inside their waits (with the cache filled this takes a few seconds)."""
    from vmc.model.learner import compiled_kernel

    if compiled_kernel() is None:  # numba not installed: the NumPy rule, nothing to compile
        return
    from vmc import Config, Learner, positioning_error

    for arm in ("arm3", "arm5"):
        learner = Learner(Config(arm=arm, seeds=(0,)))
        learner.step(1)
        positioning_error(learner, 10)
