"""The import graph of softraster (issue 16): which module may import which.

Every module's imports are read with ``ast`` -- the ones inside functions too, since an import
inside a function is still a dependency (it was how the old circles were closed) -- and checked
against :data:`LAYERS`, an ordered list of groups from the bottom of the house to the top:

* a module imports only modules of groups *below* its own; two modules of one group sit beside
  each other and import neither way;
* the modules of one package (``softraster.gl``, ``softraster.reference``, ``softraster.viewer``,
  ``softraster.commands``) may import each other, without cycles;
* the stages form a chain: a stage imports only the stages before it, plus the foundation (the
  conventions, the errors, and the records and pure maths every stage is written in);
* nobody imports the package ``softraster`` itself (its ``__init__`` sits on top of everything);
* no ``_private`` name of one module is used by another (``from m import _x`` or ``m._x``);
* there are no cycles at all.

A new module must be placed in :data:`LAYERS`; the test says so otherwise.
"""

from __future__ import annotations

import ast
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "softraster"

#: Bottom to top. Each entry is one group: the modules (or packages, meaning every module in them)
#: that sit beside each other at that height.
LAYERS: list[tuple[str, ...]] = [
    # --- foundation: what every stage is written in
    ("errors",),
    ("conventions", "version", "workers", "memory", "files"),  # workers: the thread pool of a render; memory: its big arrays; files: what a path to read is
    # Records and pure maths with no pipeline knowledge; depth_mapping holds the depth equations
    # (shading uses its linearize, depth_buffer its perspective_reversed).
    ("transforms", "mesh", "image_io", "progress", "lighting"),
    ("camera", "framebuffer", "primitives", "depth_mapping"),
    ("validate",),
    # --- the stages, in pipeline order (each its own group: a chain)
    ("vertex",),
    ("clipping",),
    ("triangle_setup",),
    ("rasterize",),
    ("interpolate",),   # the depth plane and the interpolation rules depth_buffer evaluates
    ("depth_buffer",),
    ("occlusion",),     # the depth test in two passes, hierarchical-Z culling of the second
    ("fragments",),
    ("shading",),
    ("lighting_shaders",),
    # --- what a render is made of, then the two backends
    ("coverage",),     # why a render covers nothing, from the stages (the pipeline warns with it)
    ("objects",),
    ("settings",),     # the render record every entry point hands to a backend
    ("backends",),     # stage 1 for both backends, the clip-input check, the registry of backends
    # The two backends, beside each other: the numpy pipeline (with sr.render, which dispatches
    # through backends.OTHER_BACKENDS) and GL (its shared mode draws backends.vertex_output's clip
    # coordinates; it registers itself as "gl" with backends.register_backend). Neither imports
    # the other.
    ("pipeline", "gl"),
    # --- tools, above the pipeline
    ("depth",),        # the precision analysis of depth-buffer formats (re-exports depth_mapping)
    ("reference",),
    ("scene",),
    ("zfight",),
    ("figures",),
    ("compare",),
    # golden: one module per responsibility, softraster.golden the front that re-exports them
    ("golden_store",),     # the folder on disk
    ("golden_images",),    # comparing two images
    ("golden_cluster",),   # the Dask executor
    ("golden_tasks",),     # where tasks run (processes, or golden_cluster)
    ("golden_generate",),
    ("golden_check",),
    ("golden",),
    ("stages", "explain", "testing"),
    ("viewer",),
    ("commands",),
    ("cli",),
    ("__main__",),
]

#: The chain of stages: a stage may import only the stages before it (and the foundation).
STAGES = ("vertex", "clipping", "triangle_setup", "rasterize", "interpolate", "depth_buffer", "fragments", "shading",
          "lighting_shaders")
FOUNDATION = {name for group in LAYERS[:LAYERS.index(("validate",)) + 1] for name in group}
PACKAGES = ("gl", "reference", "viewer", "commands")


def module_name(path: pathlib.Path) -> str:
    """'softraster.gl.renderer' for softraster/gl/renderer.py, 'softraster.gl' for its __init__."""
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def all_modules() -> dict[str, pathlib.Path]:
    return {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def imports_of(module: str, source: str, is_package: bool, modules) -> tuple[list[tuple[str, int]], list[str]]:
    """(imported softraster modules with line numbers, private names used from other modules)."""
    tree = ast.parse(source, module)
    package = module if is_package else module.rpartition(".")[0]
    edges, private, aliases = [], [], {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "softraster":
                continue
            for alias in node.names:
                submodule = f"{target}.{alias.name}"
                if submodule in modules:
                    edges.append((submodule, node.lineno))
                    aliases[alias.asname or alias.name] = submodule
                else:
                    edges.append((target, node.lineno))
                    if _is_private(alias.name) and target != module:
                        private.append(f"{module}:{node.lineno} imports {target}.{alias.name}")
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "softraster":
                    edges.append((alias.name, node.lineno))
                    if alias.asname:
                        aliases[alias.asname] = alias.name
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                and _is_private(node.attr)):
            private.append(f"{module}:{node.lineno} uses {aliases[node.value.id]}.{node.attr}")
    return edges, private


def graph():
    modules = all_modules()
    edges, private = {}, []
    for module, path in modules.items():
        found, names = imports_of(module, path.read_text(encoding="utf-8"), path.name == "__init__.py", modules)
        edges[module] = [(target, line) for target, line in found if target != module]
        private += names
    return modules, edges, private


def group_of(module: str) -> tuple[int, str] | None:
    """(height in LAYERS, the LAYERS name that holds it) for 'softraster.x.y', None if unplaced."""
    parts = module.split(".")[1:]
    if not parts:
        return None
    for height, group in enumerate(LAYERS):
        if parts[0] in group:
            return height, parts[0]
    return None


def strongly_connected(edges: dict[str, list]) -> list[list[str]]:
    """Tarjan's algorithm: the components with more than one module (the cycles)."""
    index, low, stack, on_stack, found, counter = {}, {}, [], set(), [], [0]

    def visit(node):
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        for target, _ in edges.get(node, ()):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(edges):
        if node not in index:
            visit(node)
    return found


@pytest.fixture(scope="module")
def import_graph():
    return graph()


def test_every_module_is_placed(import_graph):
    modules, _, _ = import_graph
    unplaced = [m for m in modules if m != "softraster" and group_of(m) is None]
    assert not unplaced, f"modules missing from LAYERS in tests/test_imports.py: {unplaced}"


def test_imports_go_down(import_graph):
    _, edges, _ = import_graph
    wrong = []
    for module, targets in edges.items():
        if module == "softraster":
            continue  # the package's __init__: the public API, on top of everything
        height, name = group_of(module)
        for target, line in targets:
            if target == "softraster":
                wrong.append(f"{module}:{line} imports the package softraster itself (its __init__ is the top)")
                continue
            target_height, target_name = group_of(target)
            if target_name == name and name in PACKAGES:
                continue  # inside one package: checked for cycles below
            if name in STAGES and target_name not in FOUNDATION and target_name not in STAGES:
                wrong.append(f"stage {module}:{line} imports {target}, neither a stage before it nor the foundation")
            elif target_height >= height:
                relation = "beside" if target_height == height else "above"
                wrong.append(f"{module}:{line} imports {target}, which sits {relation} it")
    assert not wrong, "imports against the layering:\n" + "\n".join(sorted(set(wrong)))


def test_no_cycles(import_graph):
    _, edges, _ = import_graph
    cycles = strongly_connected(edges)
    assert not cycles, f"import cycles: {cycles}"


def test_no_private_names_across_modules(import_graph):
    _, _, private = import_graph
    assert not private, "private names used across modules:\n" + "\n".join(sorted(private))


def test_the_checks_can_fail():
    """The reader and the layering on made-up sources: an upward import inside a function, a
    private name, a stage importing a tool, and a cycle are each found."""
    modules = {"softraster.vertex": None, "softraster.compare": None, "softraster.transforms": None}
    source = ("from . import transforms\n"
              "def f():\n    from .compare import diff\n    from .transforms import _hidden\n"
              "    return transforms._other\n")
    edges, private = imports_of("softraster.vertex", source, False, modules)
    assert ("softraster.compare", 3) in edges and ("softraster.transforms", 1) in edges
    assert sorted(private) == ["softraster.vertex:4 imports softraster.transforms._hidden",
                               "softraster.vertex:5 uses softraster.transforms._other"]
    assert group_of("softraster.compare")[0] > group_of("softraster.vertex")[0]
    # GL sits beside the pipeline (an import either way is "beside"), both above backends
    assert group_of("softraster.gl.renderer")[0] == group_of("softraster.pipeline")[0] > group_of("softraster.backends")[0]
    assert group_of("softraster.gl.renderer")[1] != group_of("softraster.pipeline")[1]
    assert strongly_connected({"a": [("b", 1)], "b": [("a", 2)], "c": [("a", 3)]}) == [["a", "b"]]


def test_the_public_api_is_reachable_from_the_package():
    """Every name of ``softraster.__all__`` is an attribute of the package, and the teaching tools
    need no import of their own: ``sr.explain_pixel``, ``sr.explain``, ``sr.stages``."""
    import softraster as sr
    from softraster import explain, stages

    missing = [name for name in sr.__all__ if not hasattr(sr, name)]
    assert not missing, f"softraster.__all__ names missing from the package: {missing}"
    assert sr.explain is explain and sr.stages is stages and sr.explain_pixel is explain.explain_pixel
    assert {"explain", "explain_pixel", "stages", "render", "reference"} <= set(sr.__all__)
