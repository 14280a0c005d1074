"""The browser check runs only when asked for (``make explorers-check`` sets
PCLAST_BROWSER_CHECK=1): it needs Chromium and selenium, and it runs notebooks in JupyterLab,
which the test command's nbval run already covers headless."""

import os

if os.environ.get("PCLAST_BROWSER_CHECK") != "1":
    collect_ignore_glob = ["test_*.py"]
