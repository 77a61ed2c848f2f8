"""The simulate package re-exports each protocol module's public names, with no clashes."""

import selfcal.simulate as sim


def test_exports_unique_and_present():
    assert len(set(sim.__all__)) == len(sim.__all__)
    for name in sim.__all__:
        assert hasattr(sim, name), name
    for module in (sim.luong_faugeras, sim.seo_hong, sim.radial, sim.render):
        assert set(module.__all__) <= set(sim.__all__)
