"""Shared test set-up: quiet Warp, CPU device, small shared models."""

import warp as wp

wp.config.log_level = wp.LOG_WARNING
wp.init()


import logging  # noqa: E402

import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _warp_isph_logs_reach_caplog():
    """The command line routes warp_isph's logs to stderr only (propagate off); tests that use
    caplog after a cli.main() call in the same process need them to propagate again."""
    logger = logging.getLogger("warp_isph")
    yield
    logger.propagate = True
