"""Live tests: loopback only, bounded in time; skipped without Zenoh (the [live] extra)."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator

import pytest

pytest.importorskip("zenoh")

from coopdiag.live.transport import (
    Session,
    free_port,
    loopback_endpoint,
    zenoh_config,
)


@pytest.fixture(scope="session", autouse=True)
def _design_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Agents' design cache in a temporary folder (never the user's ~/.cache)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COOPDIAG_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
        yield


@pytest.fixture(scope="session")
def _router() -> Iterator[tuple[Session, str]]:
    """One Zenoh router on a free loopback port for the whole session (opening one costs
    about 0.5 s); each test gets its own clients."""
    ep = loopback_endpoint(free_port())
    router = Session(zenoh_config(mode="router", listen=[ep]))
    try:
        yield router, ep
    finally:
        router.close()


@pytest.fixture
def router_and_client(_router: tuple[Session, str]
                      ) -> Iterator[tuple[Session, Session, Callable[..., Session]]]:
    """The shared router, one client on it, and a factory of more clients (closed after
    the test)."""
    router, ep = _router
    opened: list[Session] = []

    def client() -> Session:
        s = Session(zenoh_config(mode="client", connect=[ep]))
        opened.append(s)
        return s

    try:
        yield router, client(), client
    finally:
        for s in reversed(opened):
            s.close()


def deliver(put: Callable[[], None], got: threading.Event, attempts: int = 100) -> bool:
    """Put until ``got`` is set (subscriptions propagate asynchronously); bounded."""
    for _ in range(attempts):
        put()
        if got.wait(0.05):
            return True
    return False


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """``@pytest.mark.slow`` live tests (whole process trees) run with COOPDIAG_LIVE_SLOW=1."""
    import os

    if os.environ.get("COOPDIAG_LIVE_SLOW") == "1":
        return
    skip = pytest.mark.skip(reason="slow live test: set COOPDIAG_LIVE_SLOW=1 to run it")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
