"""The same bits on every CPU: the engine's matrix products, lengths and normal matrix are IEEE
operations in one fixed order (softraster.conventions.matrix_product, vector_dot, vector_length;
transforms.normal_matrix), not BLAS or LAPACK, whose kernels differ by CPU. Checked against
independent evaluations: Python floats in the stated order, exact rationals, numpy's own linalg
within its accuracy.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

import softraster as sr
from softraster.conventions import matrix_product, vector_dot, vector_length
from softraster.errors import ParameterError
from softraster.transforms import model_matrix, normal_matrix
from softraster.vertex import vertex_stage


def _python_product(a, b):
    """``a @ b`` in Python floats, each entry summed left to right (one rounding per operation)."""
    rows, inner, columns = len(a), len(b), len(b[0])
    result = []
    for i in range(rows):
        row = []
        for m in range(columns):
            total = float(a[i][0]) * float(b[0][m])
            for k in range(1, inner):
                total = total + float(a[i][k]) * float(b[k][m])
            row.append(total)
        result.append(row)
    return np.array(result)


@pytest.mark.parametrize("shape", [(7, 4, 4), (1, 3, 3), (50, 4, 2), (5, 1, 3)])
def test_matrix_product_is_the_left_to_right_sum_of_rounded_products(shape):
    rows, inner, columns = shape
    rng = np.random.default_rng(sum(shape))
    a = rng.normal(size=(rows, inner)) * 10.0 ** rng.integers(-8, 8, size=(rows, inner))
    b = rng.normal(size=(inner, columns)) * 10.0 ** rng.integers(-8, 8, size=(inner, columns))
    assert np.array_equal(matrix_product(a, b), _python_product(a.tolist(), b.tolist()))


def test_matrix_product_keeps_leading_dimensions_and_refuses_mismatched_shapes():
    a = np.arange(24.0).reshape(2, 3, 4)
    b = np.arange(8.0).reshape(4, 2)
    assert np.array_equal(matrix_product(a, b), _python_product(a.reshape(6, 4).tolist(), b.tolist()).reshape(2, 3, 2))
    with pytest.raises(ValueError):
        matrix_product(a, np.ones((3, 2)))


def test_the_vertex_stage_is_the_fixed_order_product():
    """clip = ((P V) M (p, 1)) with every product matrix_product's: the same bits as the Python-float
    evaluation of the same order, rounded once to float32."""
    mesh = sr.primitives.icosphere(2)
    camera = sr.Camera(eye=(0.3, -0.7, 3.1), target=(0.1, 0.2, -0.3), fov_y=53.0)
    model = model_matrix(translate=(0.2, -0.1, 0.4), rotate_deg=(10.0, 25.0, -40.0), scale=(1.5, 0.7, 1.1))
    projection, view = camera.projection_matrix(4 / 3), camera.view_matrix()
    out = vertex_stage(mesh.positions, mesh.normals, model, view, projection)
    homogeneous = [[*p, 1.0] for p in mesh.positions.tolist()]
    world = _python_product(homogeneous, model.T.tolist())
    clip = _python_product(world.tolist(), _python_product(projection.tolist(), view.tolist()).T.tolist())
    assert np.array_equal(out.clip, clip.astype(np.float32))
    assert np.array_equal(out.world_position, world[:, :3])
    assert np.array_equal(out.world_normal, _python_product(mesh.normals.tolist(), normal_matrix(model).T.tolist()))


def test_vector_length_is_the_correctly_rounded_length_at_any_scale():
    rng = np.random.default_rng(5)
    for scale in (1.0, 1e-160, 1e-300, 1e160, 1e300):
        for _ in range(200):
            v = rng.normal(size=3) * scale
            exact = Fraction(0)
            for c in v:
                exact += Fraction(float(c)) ** 2
            length = vector_length(v)
            assert abs(length - math.sqrt(float(exact / Fraction(scale) ** 2)) * scale) <= 4e-16 * length
    assert vector_length((0.0, 0.0, 0.0)) == 0.0
    assert vector_length((1.7e308, 1.7e308, 0.0)) == math.inf and vector_length((math.inf, 1.0, 0.0)) == math.inf
    assert math.isnan(vector_length((math.inf, math.nan, 0.0))) and math.isnan(vector_length((1.0, math.nan, 2.0)))
    assert vector_length((3.0, 4.0, 0.0)) == 5.0
    assert vector_dot((1.0, 2.0, 3.0), (4.0, 5.0, 6.0)) == 32.0


@pytest.mark.parametrize("scale", [1.0, 1e200, 1e-120, 3e-300])
def test_normal_matrix_is_the_inverse_transpose_at_any_scale(scale):
    rng = np.random.default_rng(11)
    for _ in range(20):
        model = np.eye(4)
        model[:3, :3] = rng.normal(size=(3, 3)) * scale
        normals = normal_matrix(model)
        assert np.all(np.isfinite(normals))
        # N^T A = I: the rows of A^T N ... checked as (A^-1)^T A^T = I to the matrix's condition
        identity = matrix_product(normals.T, model[:3, :3])
        condition = np.linalg.cond(model[:3, :3])
        assert np.abs(identity - np.eye(3)).max() <= 1e-14 * condition


def test_a_singular_block_is_still_refused():
    model = np.eye(4)
    model[2, :3] = model[0, :3] + model[1, :3]
    with pytest.raises(ParameterError, match="invertible"):
        normal_matrix(model)
    with pytest.raises(ParameterError, match="invertible"):
        normal_matrix(np.diag([1.0, 1.0, 0.0, 1.0]))


#: Engine modules and the functions in them allowed a BLAS product, with the reason.
ALLOWED = {
    ("clipping.py", "plane_distances"): "planes of 0 and +-1 coefficients: one rounded sum w +- c, in any order",
    ("clipping.py", "plane_distance"): "the same, one plane",
    ("clipping.py", "outcodes"): "integer bits",
}
ENGINE = ("vertex.py", "transforms.py", "camera.py", "clipping.py", "triangle_setup.py", "rasterize.py",
          "interpolate.py", "depth_buffer.py", "fragments.py", "framebuffer.py", "pipeline.py", "lighting.py",
          "lighting_shaders.py", "shading.py", "occlusion.py", "primitives.py", "scene.py", "mesh.py",
          "conventions.py", "stages.py", "objects.py", "backends.py")
#: numpy functions whose results depend on the CPU (BLAS, LAPACK, SVML kernels).
MACHINE_DEPENDENT = {"power", "matmul", "dot", "vdot", "inner", "einsum", "tensordot", "inv", "det", "norm", "solve",
                     "exp", "exp2", "log", "log2", "tan", "arctan", "arctan2", "sin", "cos", "float_power"}


def test_no_engine_module_uses_a_machine_dependent_kernel():
    """A static scan: no ``@`` and no numpy call of :data:`MACHINE_DEPENDENT` in the engine's
    modules (the reference pipeline's too), but the allowed ones, each with its reason; a norm
    along an axis (``np.linalg.norm(x, axis=1)``) is numpy's own reduction of the squares, not BLAS."""
    import ast
    import pathlib

    package = pathlib.Path(sr.__file__).parent
    paths = [package / name for name in ENGINE] + sorted((package / "reference").glob("*.py"))
    found = []

    class Scan(ast.NodeVisitor):
        def __init__(self, path):
            self.path, self.where = path, ["<module>"]

        def visit_FunctionDef(self, node):
            self.where.append(node.name)
            self.generic_visit(node)
            self.where.pop()

        visit_AsyncFunctionDef = visit_FunctionDef

        def flag(self, node, what):
            if (self.path.name, self.where[-1]) not in ALLOWED:
                found.append(f"{self.path.name}:{node.lineno} ({self.where[-1]}): {what}")

        def visit_BinOp(self, node):
            if isinstance(node.op, ast.MatMult):
                self.flag(node, "@")
            squared = isinstance(node.right, ast.Constant) and node.right.value == 2  # numpy: square(x), exact
            if isinstance(node.op, ast.Pow) and not squared and not all(_constant(s) for s in (node.left, node.right)):
                self.flag(node, "**")  # an array's ** is numpy's power
            self.generic_visit(node)

        def visit_Call(self, node):
            function = node.func
            if (isinstance(function, ast.Attribute) and function.attr in MACHINE_DEPENDENT
                    and ast.unparse(function.value) in ("np", "numpy", "np.linalg")
                    and not (function.attr == "norm" and any(k.arg == "axis" for k in node.keywords))):
                self.flag(node, ast.unparse(function))
            elif isinstance(function, ast.Attribute) and function.attr == "dot":  # an array's .dot: BLAS
                self.flag(node, ast.unparse(function))
            self.generic_visit(node)

    for path in paths:
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):  # numpy's kernels imported under other names
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("numpy"):
                found += [f"{path.name}:{node.lineno}: from {node.module} import {a.name}" for a in node.names
                          if a.name in MACHINE_DEPENDENT]
        Scan(path).visit(tree)
    assert not found, found


def _constant(node) -> bool:
    """A number written in the source (or its negation): Python computes ``2.0 ** -40`` itself."""
    import ast

    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        node = node.operand
    return isinstance(node, ast.Constant) and isinstance(node.value, (int, float))
