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

# One DDS domain per pytest process, so parallel test runs on one machine never see each
# other's topics; discovery stays on this machine.
os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(10, 99)))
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
