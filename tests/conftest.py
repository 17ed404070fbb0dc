import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The app package lives at the top level next to src/; make it importable without installing it.
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
os.environ.setdefault("MPLBACKEND", "Agg")
