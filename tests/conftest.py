"""Shared test set-up: quiet Warp, CPU device, small shared models."""

import warp as wp

wp.config.log_level = wp.LOG_WARNING
wp.init()
