"""The Warp projection and culling engine (imports Warp)."""

import warp as _wp

# no banner or per-module load lines (warp.LOG_INFO brings them back)
_wp.config.quiet = True
_wp.config.log_level = _wp.LOG_WARNING

from .cameras import CameraSpec, camera_specs  # noqa: E402
from .device import resolve_device  # noqa: E402
from .kernels import CULL_BITS  # noqa: E402
from .pipeline import project  # noqa: E402
from .projector import Projector  # noqa: E402
from .results import CompactProjection, Projection  # noqa: E402

__all__ = ["CULL_BITS", "CameraSpec", "CompactProjection", "Projection", "Projector", "camera_specs", "project",
           "resolve_device"]
