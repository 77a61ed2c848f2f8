"""The simulate package re-exports each protocol module's public names, with no clashes."""

import selfcal.simulate as sim

MODULES = (
    sim.luong_faugeras, sim.seo_hong, sim.radial, sim.lenses, sim.scene, sim.render, sim.sequences, sim.courtyard,
    sim.zoom_lens,
)  # fmt: skip
# The renderer's names from before it was split into lenses, scene, render and sequences.
RENDERER = {
    "RENDER_IMAGE_SIZE", "Lens", "PolynomialLens", "FisheyeLens", "CallableLens", "TexturedScene", "make_scene",
    "look_at", "render_view", "project_points", "RenderedSequence", "render_sequence", "moving_sequence",
    "rotating_sequence", "fisheye_sequence", "translation_sequence", "plane_sequence",
}  # fmt: skip


def test_exports_unique_and_present():
    assert len(set(sim.__all__)) == len(sim.__all__)
    for name in sim.__all__:
        assert hasattr(sim, name), name
    assert set(sim.__all__) == {name for module in MODULES for name in module.__all__}
    assert RENDERER <= set(sim.__all__)


def test_each_name_is_defined_where_it_is_exported():
    for module in MODULES:
        for name in module.__all__:
            value = getattr(module, name)
            assert getattr(value, "__module__", module.__name__) == module.__name__, name
