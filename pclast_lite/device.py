"""The torch device and thread count, chosen once for the whole package.

Everything runs on the CPU unless ``PCLAST_DEVICE`` names another torch device. The intra-op
thread count follows the machine's cores (``PCLAST_THREADS`` overrides it), because torch's
default can oversubscribe small machines.
"""

from __future__ import annotations

import os

import torch

DEVICE = torch.device(os.environ.get("PCLAST_DEVICE", "cpu"))
"""The device every model and tensor of pclast_lite lives on."""

THREADS = int(os.environ.get("PCLAST_THREADS", str(os.cpu_count() or 1)))
"""Intra-op threads torch uses."""

torch.set_num_threads(THREADS)
