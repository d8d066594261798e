"""Shared by the property tests (``test_properties_*``): the hypothesis settings profiles.

``ci`` (the default): few, deterministic examples and no example database, so the suite
stays quick and a failure reproduces; ``thorough``: many random examples, for a local
search (``HYPOTHESIS_PROFILE=thorough pytest tests/test_properties_*.py``); ``mutation``:
the ``ci`` examples without shrinking a failure (tools/mutation_check.sh only needs to
know that a test fails)."""
import os

from hypothesis import HealthCheck, Phase, settings

settings.register_profile("ci", max_examples=25, deadline=None, derandomize=True, database=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", max_examples=500, deadline=None, database=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("mutation", parent=settings.get_profile("ci"),
                          phases=[Phase.explicit, Phase.reuse, Phase.generate])


def load_profile() -> None:
    """Load the profile ``HYPOTHESIS_PROFILE`` names (default ``ci``); each property module
    calls it when it is imported."""
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
