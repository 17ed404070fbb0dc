import os

# The tests import `vmc` and `app` as installed (`pip install -e .` installs both).
os.environ.setdefault("MPLBACKEND", "Agg")
