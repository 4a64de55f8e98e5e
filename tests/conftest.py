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


@pytest.fixture(scope="session")
def case_file(tmp_path_factory):
    """The FMI tests' coarse y-z tank (fmi_tank.CASE_TOML) as a case file."""
    from fmi_tank import CASE_TOML

    path = tmp_path_factory.mktemp("case") / "tank.toml"
    path.write_text(CASE_TOML)
    return path


@pytest.fixture(scope="session")
def tank_fmu(case_file, tmp_path_factory):
    """The FMU of ``case_file``, built once for every test file that runs it."""
    from warp_isph.adapters.fmi import build_fmu

    return build_fmu(str(case_file), tmp_path_factory.mktemp("fmu") / "tank.fmu")
