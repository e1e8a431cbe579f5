"""The pipeline written to be read: one short file per stage, top to bottom.

Read these files in this order; each calls the same rule functions as the fast, vectorised
engine next door (``softraster/*.py``), so that every rule lives in one place and the two
pipelines give bit-identical framebuffers (tests/test_reference.py checks it)::

    vertex.py       object -> world -> clip space                      (engine: vertex.py)
    clipping.py     Sutherland-Hodgman, one polygon edge at a time     (engine: clipping.py)
    setup.py        divide, viewport, snap to 1/256 pixel, cull        (engine: triangle_setup.py)
    rasterize.py    edge functions at each pixel centre, fill rule     (engine: rasterize.py)
    depth_buffer.py   GL_LESS, fragment by fragment, in draw order       (engine: depth_buffer.py)
    interpolate.py  screen and perspective-correct barycentrics        (engine: interpolate.py, fragments.py)
    shading.py      the colour of one pixel, every shading             (engine: shading.py, lighting*.py)
    pipeline.py     render(): the loops that tie the stages together

Loops per triangle, per polygon edge and per pixel are allowed here, and only here: the
reference is slow (about 10^4 to 10^5 times the engine), and meant for small frames, single
pixels (``softraster explain``) and reading.
"""

from .pipeline import render

__all__ = ["render"]
