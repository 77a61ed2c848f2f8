"""The stages of ``selfcal.calibrate``, each a module with a public ``run(...)`` returning a frozen record:
:mod:`.features` (thumbnails, image features, pair geometries), :mod:`.lens` (the distortion-first path and
distortion only), :mod:`.moving` (Kruppa, then the global refinement), :mod:`.rotating` (the rotating/zooming
camera) and :mod:`.verdict` (the final checks). The order of the stages is :func:`selfcal.pipeline.calibrate`'s.
"""
