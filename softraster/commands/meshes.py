"""``softraster meshes``: the built-in meshes with their parameters, and the mesh files that a
bare name on the command line (or ``load_mesh``) finds in SOFTRASTER_MESH_PATH."""

from __future__ import annotations

import argparse
import os

from ..mesh import search_path_mesh_files
from ..primitives import BUILTIN_MESHES
from ..scene import builtin_parameters
from .common import add_json, print_json


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "meshes",
        help="list the built-in meshes and their parameters, and the mesh files found",
        description="List the built-in meshes (use as SOURCE, e.g. 'icosphere:subdivisions=4,radius=1.5') with "
        "each parameter's default, and the mesh files of the mesh search path (SOFTRASTER_MESH_PATH, or the "
        "project's ../shared/meshes when it is unset) that a bare file name finds.",
    )
    add_json(parser, "print the list as JSON")
    parser.set_defaults(func=run)


def builtin_listing() -> list[dict]:
    """[{name, parameters {name: default}, summary}] of the built-in meshes, in their order."""
    listing = []
    for name, function in BUILTIN_MESHES.items():
        summary = (function.__doc__ or "").strip().splitlines()[0] if function.__doc__ else ""
        listing.append({"name": name, "parameters": builtin_parameters(name), "summary": summary})
    return listing


def mesh_files() -> list[dict]:
    """[{folder, files}] of the mesh search path (without a scene folder), files sorted by name."""
    return search_path_mesh_files(None)


def run(arguments: argparse.Namespace) -> int:
    builtins, files = builtin_listing(), mesh_files()
    if arguments.json:
        print_json({"builtin": builtins, "search_path": files})
        return 0
    print("built-in meshes (SOURCE = name or name:key=value,...):")
    for item in builtins:
        parameters = ",".join(f"{key}={value!r}" for key, value in item["parameters"].items())
        print(f"  {item['name']}:{parameters}")
        if item["summary"]:
            print(f"      {item['summary']}")
    print("mesh files (found by a bare file name, e.g. softraster render suzanne.obj):")
    if not files:
        print("  none: the search path is empty (set SOFTRASTER_MESH_PATH)")
    for entry in files:
        state = ("" if entry["exists"] else " (not a folder)" if os.path.exists(entry["folder"])
                 else " (does not exist)")
        print(f"  {entry['folder']}{state}: {', '.join(entry['files']) or 'no mesh files'}")
    return 0
