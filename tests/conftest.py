"""Imported by pytest before any test module: importing flexmech here, before a test module
imports NumPy, lets flexmech's one-BLAS-thread default take effect in every worker
(see ``src/flexmech/__init__.py``)."""

import flexmech  # noqa: F401
