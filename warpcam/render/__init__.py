"""Synthetic images: star fields with Gaussian PSFs and a sensor model (Warp kernels)."""

from .starfield import ZERO_MAG_FLUX_E_S, Sensor, StarField, apply_sensor, render_starfield, splat_gaussians

__all__ = ["ZERO_MAG_FLUX_E_S", "Sensor", "StarField", "apply_sensor", "render_starfield", "splat_gaussians"]
