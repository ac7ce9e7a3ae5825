"""Shared test fixtures: the tallies printed at the end of a run (bad inputs, faults).

The test process runs one BLAS thread, as the CLI and its workers do
(gustloads.threads): on 2 shared cores, threaded OpenBLAS spins on the small
matrices of these tests and about doubles their CPU time. Set before numpy
loads; a thread count the user exported is kept.

``make test`` runs on two pytest-xdist workers (``-n 2 --dist loadfile``: each
test file whole in one worker, so module fixtures run once and a module's closing
check sees all its cases). Each worker sends its tallies to the controller at the
end (``workeroutput``), which adds them up and prints them; a run without xdist
prints its own.
"""

from gustloads.threads import one_blas_thread

one_blas_thread()

import pytest  # noqa: E402

_KEY = "gustloads_tallies"


class Tallies:
    """Counts of one pytest process (or, in the controller, summed over its workers).

    ``bad_tried``/``bad_failed``: bad inputs by module (sets of case names);
    ``faults_*``: injected faults by test name, results lost, files that say complete
    but are not (tests/cli/test_faults.py).
    """

    def __init__(self):
        self.bad_tried: dict[str, set] = {}
        self.bad_failed: dict[str, set] = {}
        self.faults_injected: set = set()
        self.faults_survived: set = set()
        self.faults_lost = 0
        self.faults_false_complete = 0

    def as_dict(self) -> dict:
        """Plain lists and ints (what execnet can send)."""
        return {"bad_tried": {k: sorted(v) for k, v in self.bad_tried.items()},
                "bad_failed": {k: sorted(v) for k, v in self.bad_failed.items()},
                "faults_injected": sorted(self.faults_injected),
                "faults_survived": sorted(self.faults_survived),
                "faults_lost": self.faults_lost,
                "faults_false_complete": self.faults_false_complete}

    def add(self, d: dict) -> None:
        """Add a worker's :meth:`as_dict`."""
        for name in ("bad_tried", "bad_failed"):
            mine = getattr(self, name)
            for module, cases in d[name].items():
                mine.setdefault(module, set()).update(cases)
        self.faults_injected.update(d["faults_injected"])
        self.faults_survived.update(d["faults_survived"])
        self.faults_lost += d["faults_lost"]
        self.faults_false_complete += d["faults_false_complete"]

    def lines(self) -> list[str]:
        out = []
        tried = sum(len(v) for v in self.bad_tried.values())
        if tried:
            failed = sum(len(v) for v in self.bad_failed.values())
            out.append(f"bad inputs tried {tried}, rejected cleanly {tried - failed}")
        if self.faults_injected:
            out.append(f"faults injected {len(self.faults_injected)}, survived "
                       f"{len(self.faults_survived)}, results lost {self.faults_lost}, files "
                       f"that say complete but are not: {self.faults_false_complete}")
        return out


def tallies(config) -> Tallies:
    """This process's :class:`Tallies` (created on first use)."""
    t = getattr(config, "_" + _KEY, None)
    if t is None:
        t = Tallies()
        setattr(config, "_" + _KEY, t)
    return t


def pytest_sessionfinish(session):
    if hasattr(session.config, "workeroutput"):  # an xdist worker: hand the counts over
        session.config.workeroutput[_KEY] = tallies(session.config).as_dict()


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    """xdist controller: add up a finished worker's tallies."""
    d = getattr(node, "workeroutput", {}).get(_KEY)
    if d is not None:
        tallies(node.config).add(d)


def pytest_terminal_summary(terminalreporter, config):
    for line in tallies(config).lines():
        terminalreporter.write_line(line)


@pytest.fixture
def record(request):
    """``with record(case_id):`` counts the case of the calling module, and a failure in it."""
    t = tallies(request.config)
    module = request.module.__name__
    tried = t.bad_tried.setdefault(module, set())
    failed = t.bad_failed.setdefault(module, set())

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
def run_tallies(request) -> Tallies:
    """This process's tallies (the fault tests count into them)."""
    return tallies(request.config)


@pytest.fixture
def bad_input_tally(request) -> Tallies:
    """This process's tallies, for a module's closing check (``bad_tried``/``bad_failed``)."""
    return tallies(request.config)
