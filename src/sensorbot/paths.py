"""Where sensorbot's own files are: the repository root, its ``conf/`` tree, the packaged data."""

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_DIR.parents[1]
CONF_DIR = REPO_ROOT / "conf"
DATA_DIR = PACKAGE_DIR / "data"
