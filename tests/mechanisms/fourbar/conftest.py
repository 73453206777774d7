"""Fixtures of the four-bar tests (builders live in fourbar_cases.py)."""

from __future__ import annotations

import pytest
from fourbar_cases import VARIANTS, table_7_1

from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.geometry import from_config


@pytest.fixture
def preset_fourbar():
    return from_config(load_config(preset="cho1995-fourbar"))


@pytest.fixture(params=list(VARIANTS))
def variant(request):
    return table_7_1(**VARIANTS[request.param])
