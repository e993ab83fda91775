"""The Warp projection and culling engine (imports Warp)."""

import warp as _wp

# no banner or per-module load lines (warp.LOG_INFO brings them back)
_wp.config.quiet = True
_wp.config.log_level = _wp.LOG_WARNING

from .pipeline import (  # noqa: E402
    CULL_BITS,
    CameraSpec,
    CompactProjection,
    Projection,
    camera_specs,
    project,
    resolve_device,
)

__all__ = ["CULL_BITS", "CameraSpec", "CompactProjection", "Projection", "camera_specs", "project",
           "resolve_device"]
