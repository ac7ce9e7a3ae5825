"""Shared test fixtures: the bad-input tally of the corpus tests.

The test process runs one BLAS thread, as the CLI and its workers do
(gustloads.threads): on 2 shared cores, threaded OpenBLAS spins on the small
matrices of these tests and about doubles their CPU time. Set before numpy
loads; a thread count the user exported is kept.
"""

from gustloads.threads import one_blas_thread

one_blas_thread()

import pytest  # noqa: E402

TALLY_PLUGIN = "gustloads-bad-input-tally"


class _Tally:
    """Bad inputs tried and rejected cleanly, summed over the test modules of a run."""

    def __init__(self):
        self.tried: dict[str, set] = {}
        self.failed: dict[str, set] = {}

    def pytest_terminal_summary(self, terminalreporter):
        tried = sum(len(v) for v in self.tried.values())
        failed = sum(len(v) for v in self.failed.values())
        terminalreporter.write_line(f"bad inputs tried {tried}, rejected cleanly "
                                    f"{tried - failed}")


def _tally(config) -> _Tally:
    plugin = config.pluginmanager.get_plugin(TALLY_PLUGIN)
    if plugin is None:
        plugin = _Tally()
        config.pluginmanager.register(plugin, TALLY_PLUGIN)
    return plugin


@pytest.fixture
def record(request):
    """``with record(case_id):`` counts the case of the calling module, and a failure in it."""
    tally = _tally(request.config)
    module = request.module.__name__
    tried = tally.tried.setdefault(module, set())
    failed = tally.failed.setdefault(module, set())

    class _Record:
        def __init__(self, name):
            self.name = name

        def __enter__(self):
            tried.add(self.name)

        def __exit__(self, exc_type, exc, tb):
            if exc_type is not None:
                failed.add(self.name)
            return False

    return _Record


@pytest.fixture
def bad_input_tally(request) -> _Tally:
    """The run's tally, for a module's closing check."""
    return _tally(request.config)
