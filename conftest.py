"""Session-wide test set-up.

The notebooks write their report into ``$PNEUSID_REPORT_DIR``; under ``make test``
(nbval executes them in order, 01 → 05, chained through that folder) it is a
fresh temporary folder, so tests never touch ``reports/`` or the shipped logs.
"""

import os
import tempfile

os.environ.setdefault("PNEUSID_REPORT_DIR", tempfile.mkdtemp(prefix="pneusid-nbval-"))
os.environ.setdefault("MPLBACKEND", "Agg")
