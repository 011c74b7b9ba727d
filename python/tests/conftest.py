"""Shared paths of the Python test suite (run from anywhere: `pytest python/tests`)."""

import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
FIXTURES = pathlib.Path(__file__).resolve().parent / "fixtures"
SHIPPED_MODEL = REPO / "fixtures" / "model" / "policy.safetensors"


@pytest.fixture
def repo():
    return REPO
