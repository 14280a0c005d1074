"""Test-wide settings, loaded by pytest for any test path (``notebooks/``, ``tests/`` or both).

The environment is set at import, before nbval starts any notebook kernel, so kernels inherit
it: the quick profile and no progress bars. (No MPLBACKEND here: kernels must keep the inline
backend so that figures appear as the same outputs the committed notebooks hold.)
"""

import os

os.environ["PCLAST_PROFILE"] = "quick"
os.environ["PCLAST_QUIET"] = "1"
