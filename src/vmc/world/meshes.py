"""Meshes for drawing an arm: where a URDF's mesh files are, and the visual model for the viewer.

Learning never needs meshes (the arm model reads the URDF with `load_meshes=False`); only the
drawing does, so they are loaded here, on demand. Mesh file names are resolved the way ROS users
expect:

- `package://X/rest`: a folder X next to the URDF or next to any folder above it, or a folder
  above the URDF that is itself called X; then each folder of the search path (X inside it, or the
  folder itself if it is called X);
- a relative path: next to the URDF, then in each folder of the search path;
- `file:///abs` and absolute paths as they are.

The search path is the folders given (the app's `--package-path`), then $VMC_PACKAGE_PATH and
$ROS_PACKAGE_PATH (os.pathsep-separated). A mesh that is not found is drawn as the link's
collision geometry (when that is found or is a primitive), else as a small sphere, with one
warning line naming the file and the fallback. A file that is found but is not a mesh is an error.
"""

from __future__ import annotations

import copy
import functools
import os
from pathlib import Path

import numpy as np
import yourdfpy

from ..core.checks import first_line as _first_line
from .robot import ArmModel
from .urdf import RobotModelError

PACKAGE_PATH_ENV = "VMC_PACKAGE_PATH"
ROS_PACKAGE_PATH_ENV = "ROS_PACKAGE_PATH"


def search_path(extra=()) -> list[Path]:
    """The folders meshes are looked for in beyond the URDF's own tree: `extra`, then the environment's."""
    folders = [Path(p).expanduser() for p in extra]
    for variable in (PACKAGE_PATH_ENV, ROS_PACKAGE_PATH_ENV):
        folders += [Path(p).expanduser() for p in os.environ.get(variable, "").split(os.pathsep) if p]
    return folders


def mesh_candidates(filename: str, urdf_dir: Path | None, search=()) -> list[Path]:
    """Where the mesh `filename` of a URDF in `urdf_dir` may be, in the order they are tried."""
    search = [Path(p) for p in search]
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        out = []
        for folder in ([urdf_dir, *urdf_dir.parents] if urdf_dir is not None else []):
            out.append(folder / package / rest)
            if folder.name == package:
                out.append(folder / rest)
        for folder in search:
            out += [folder / package / rest] + ([folder / rest] if folder.name == package else [])
        return out
    if filename.startswith("file://"):
        return [Path(filename[len("file://"):])]
    path = Path(filename).expanduser()
    if path.is_absolute():
        return [path]
    return ([urdf_dir / path] if urdf_dir is not None else []) + [folder / path for folder in search]


def resolve_mesh(filename: str, urdf_dir: Path | None, search=()) -> Path | None:
    """The first existing file among `mesh_candidates`, or None."""
    return next((p for p in mesh_candidates(filename, urdf_dir, search) if p.is_file()), None)


def visual_model(arm: ArmModel, package_path=(), warn=None):
    """A yourdfpy.URDF of `arm` (lengthening included) with its visual meshes loaded, for drawing.

    `package_path`: extra folders to look for meshes in. `warn(line)` is called once per missing
    mesh file (default: print to stderr). Raises RobotModelError (one line) for a mesh file that is
    there but is not a mesh.
    """
    if warn is None:
        import sys

        def warn(line):
            print(f"warning: {line}", file=sys.stderr, flush=True)

    folders = search_path(package_path)
    urdf_dir = arm.source.parent if arm.source is not None else None
    robot = copy.deepcopy(arm.urdf.robot)
    where = (f"next to {arm.source.name}, up its folder tree" if arm.source is not None else "(no URDF folder: a saved map)")
    where += f" and in ${PACKAGE_PATH_ENV}" + (f" {[str(f) for f in folders]}" if folders else " (unset)")
    for link in robot.links:
        substitutes = None
        visuals = []
        for visual in link.visuals:
            mesh = visual.geometry.mesh if visual.geometry is not None else None
            if mesh is None:
                visuals.append(visual)
                continue
            found = resolve_mesh(mesh.filename, urdf_dir, folders)
            if found is not None:
                mesh.filename = str(found)
                visuals.append(visual)
                continue
            if substitutes is None:
                substitutes = _collision_visuals(link, urdf_dir, folders)
                visuals += substitutes or [_sphere(visual, arm)]
            warn(f"mesh {mesh.filename} of link {link.name!r} not found ({where}); drawing "
                 f"{'its collision geometry' if substitutes else 'a small sphere'} instead")
        link.visuals = visuals
    try:
        return _MeshCheckedURDF(robot=robot, build_scene_graph=True, load_meshes=True,
                                filename_handler=lambda fname: fname)
    except RobotModelError:
        raise
    except Exception as exc:
        raise RobotModelError(f"cannot build the drawing of {arm.name!r}: {_first_line(exc)}") from None


def _collision_visuals(link, urdf_dir, folders) -> list:
    """The link's collision geometry as visuals, where it is a primitive or a mesh that is found."""
    out = []
    for collision in link.collisions:
        geometry = copy.deepcopy(collision.geometry)
        if geometry is None:
            continue
        if geometry.mesh is not None:
            found = resolve_mesh(geometry.mesh.filename, urdf_dir, folders)
            if found is None:
                continue
            geometry.mesh.filename = str(found)
        out.append(yourdfpy.Visual(name=f"{link.name}_collision_{len(out)}", origin=collision.origin, geometry=geometry))
    return out


def _sphere(visual, arm: ArmModel):
    reach = float(np.linalg.norm(arm.origins[:, :3, 3], axis=-1).sum() + arm.last_segment_length)
    return yourdfpy.Visual(name=visual.name, origin=visual.origin,
                           geometry=yourdfpy.Geometry(sphere=yourdfpy.Sphere(radius=max(0.005, 0.02 * reach))))


class _MeshCheckedURDF(yourdfpy.URDF):
    """yourdfpy.URDF that refuses a mesh file it cannot read (instead of drawing nothing for it) and
    reads each file once per process (a lengthened arm is drawn anew from the same files)."""

    def _geometry2trimeshscene(self, geometry, load_file, force_mesh, skip_materials):
        if geometry.mesh is None or not load_file or force_mesh:
            return super()._geometry2trimeshscene(geometry, load_file, force_mesh, skip_materials)
        path = self._filename_handler(fname=geometry.mesh.filename)
        scene = _read_mesh(path, os.path.getmtime(path), bool(skip_materials)).copy()
        return scene if geometry.mesh.scale is None else scene.scaled(geometry.mesh.scale)


@functools.lru_cache(maxsize=512)
def _read_mesh(path: str, mtime: float, skip_materials: bool):
    """The trimesh.Scene in a mesh file (cached by path and modification time); copy before changing it."""
    import trimesh

    try:
        scene = trimesh.load(path, ignore_broken=True, force="scene", skip_materials=skip_materials)
    except Exception as exc:
        raise RobotModelError(f"mesh file {path} is not a mesh trimesh can read ({_first_line(exc)})") from None
    if not len(scene.geometry):
        raise RobotModelError(f"mesh file {path} is not a mesh (trimesh found no geometry in it)")
    return scene
