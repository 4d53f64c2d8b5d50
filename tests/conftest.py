"""Shared pytest setup: every ROS test runs on loopback in a domain of its own."""

from __future__ import annotations

import os
import random
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
HYDRA_APARTMENT = SHARED / "data" / "hydra" / "apartment_dsg.json"

# One DDS domain per pytest process, so parallel test runs on one machine (and the workers
# of one `pytest -n N` run, pytest-xdist) never see each other's topics: each takes a free
# domain of 10..99 and holds its lock (`dsgnav_lab.domains`) for the session, so that no
# `dsgnav run` of another process (they take free domains from 101 down) lands in it either.
# Discovery stays on this machine.


def _own_domain() -> object | None:
    from dsgnav_lab.domains import DomainBusy, acquire_domain

    inherited = os.environ.get("DSGNAV_TEST_DOMAIN_PID")  # set by a parent pytest (xdist's)
    if "ROS_DOMAIN_ID" in os.environ and inherited is None:  # chosen by whoever runs the tests
        return None
    os.environ["DSGNAV_TEST_DOMAIN_PID"] = str(os.getpid())
    seed = os.environ.get("PYTEST_XDIST_TESTRUNUID", "") + os.environ.get(
        "PYTEST_XDIST_WORKER", str(os.getpid())
    )
    first = random.Random(seed).randint(10, 99)
    for k in range(90):
        domain = 10 + (first - 10 + k) % 90
        try:
            lock = acquire_domain(domain)
        except DomainBusy:
            continue
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        return lock
    os.environ["ROS_DOMAIN_ID"] = str(first)  # every one held: share, as before
    return None


_DOMAIN_LOCK = _own_domain()  # held while this process lives
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "1")


@pytest.fixture(scope="session")
def python_exe() -> str:
    return sys.executable


@pytest.fixture(scope="session")
def hydra_apartment() -> Path:
    if not HYDRA_APARTMENT.is_file():
        pytest.skip(f"{HYDRA_APARTMENT} not present")
    return HYDRA_APARTMENT
