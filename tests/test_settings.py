"""The render record (softraster.settings.RenderSettings, issue 16): one validated record through
sr.render, render_gl and scenes, its defaults the front doors' defaults."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

import softraster as sr
from softraster.gl import render_gl
from softraster.pipeline import render_with
from softraster.scene import scene_from_dict
from softraster.settings import RenderSettings

MESH = sr.primitives.icosphere(1)
CAMERA = sr.Camera(eye=(0.3, 0.2, 4.0))


@pytest.mark.parametrize("front_door", [sr.render, render_gl])
def test_the_front_doors_defaults_are_the_records(front_door):
    parameters = inspect.signature(front_door).parameters
    renamed = {"light": "lights"}
    checked = 0
    for name, parameter in parameters.items():
        field = renamed.get(name, name)
        if field in RenderSettings.__dataclass_fields__ and field != "camera":
            assert parameter.default == RenderSettings.__dataclass_fields__[field].default, name
            checked += 1
    # size, shading, model, cull, background, light, material, depth_format, depth_mode, and for
    # sr.render precision (GL computes in float32 whatever the record says)
    assert checked == (10 if front_door is sr.render else 9)
    assert ("precision" in parameters) == (front_door is sr.render)


def test_the_record_is_frozen_and_stores_what_the_stages_use():
    settings = RenderSettings(CAMERA, [32, 24], "phong", background=(0.1, 0.2, 0.3), lights=sr.PointLight())
    assert settings.size == (32, 24) and settings.cull == "none"
    assert settings.background.dtype == np.float32 and settings.background.tolist() == pytest.approx([0.1, 0.2, 0.3, 1])
    assert settings.model.shape == (4, 4) and np.array_equal(settings.model, np.eye(4))
    assert settings.lights == (sr.PointLight(),) and settings.material == sr.Material()
    with pytest.raises(dataclasses.FrozenInstanceError):
        settings.size = (8, 8)


@pytest.mark.parametrize("field, value", [("size", (0, 8)), ("shading", "toon"), ("model", np.eye(3)),
                                          ("cull", "sideways"), ("background", (1, 2)), ("lights", [1]),
                                          ("material", "shiny"), ("depth_format", "unorm8"), ("depth_mode", "upside")])
def test_a_bad_field_names_itself(field, value):
    names = {"lights": "light"}
    with pytest.raises(sr.ParameterError) as error:
        RenderSettings(CAMERA, **{field: value})
    assert names.get(field, field) in str(error.value)
    with pytest.raises(sr.ParameterError, match=names.get(field, field)):  # the front door says the same
        sr.render(MESH, CAMERA, **{names.get(field, field): value})


def test_objects_keep_their_own_model_cull_and_material():
    objects = [sr.Object(MESH), sr.Object(MESH, model=sr.model_matrix(translate=(1, 0, 0)))]
    settings = RenderSettings(CAMERA, (16, 16), objects=objects)
    assert settings.objects == tuple(objects) and settings.model is None and settings.material is None
    with pytest.raises(sr.ParameterError, match="cull"):
        RenderSettings(CAMERA, objects=objects, cull="back")
    with pytest.raises(sr.ParameterError, match="objects"):
        RenderSettings(CAMERA, objects=MESH)


def test_viewport_rounding_is_decided_by_the_programme():
    """flat has a geometry stage in GL (no fused multiply-add in its viewport); the others not."""
    assert not RenderSettings(CAMERA, shading="flat").viewport_fma
    assert all(RenderSettings(CAMERA, shading=name).viewport_fma for name in sr.shading_names() if name != "flat")


@pytest.mark.parametrize("shading", ["flat", "phong"])
def test_the_front_door_and_the_record_render_the_same_bits(shading):
    """sr.render(mesh, camera, ...) and render_with(mesh, RenderSettings(...)) agree bit for bit,
    and a scene renders what its record says; flat and phong differ in viewport rounding, so
    passing the wrong rounding would change the depth (tested against GL in test_gl_parity)."""
    model = sr.model_matrix(rotate_deg=(20, 30, 0))
    fb = sr.render(MESH, CAMERA, (40, 30), shading, model, "back", (0.2, 0.2, 0.2))
    settings = RenderSettings(CAMERA, (40, 30), shading, model, "back", (0.2, 0.2, 0.2))
    again = render_with(MESH, settings)
    for name in ("color", "depth", "triangle_id", "bary"):
        assert np.array_equal(getattr(fb, name), getattr(again, name)), name
    scene = scene_from_dict({"mesh": {"builtin": "icosphere", "subdivisions": 1}, "size": [40, 30], "shading": shading,
                             "camera": {"eye": [0.3, 0.2, 4.0]}}, "inline")
    record = scene.render_settings()
    assert record.shading == shading and record.size == (40, 30) and record.lights == tuple(scene.lights)
    assert np.array_equal(scene.render().depth, render_with(scene.mesh, record).depth)
