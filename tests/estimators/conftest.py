"""Make the package importable from a source checkout (src layout, not installed)."""

import sys
from pathlib import Path

try:
    import shaketable  # noqa: F401
except ImportError:  # pragma: no cover - depends on how the tests are run
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "src"))
