"""Where an object came from, as a grasp record names it, and loading it back from that name.

Library objects are named by their id (content-hashed, regenerated on load). Objects loaded from
a file or an exported folder are named by the absolute path, the import options and the sha256 of
the file's (or folder's) content, so that `verify`, `refine`, `viz` and `evaluate` load exactly the
object a grasp was made on, and a moved or edited source is a clear error naming the hash.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from graspopt.objects.instance import ObjectError, ObjectInstance

# The files of an exported folder (`export_object`) that make up its content.
EXPORT_FILES = ("mesh.obj", "face_labels.json", "pieces.json", "meta.json")


def source_digest(path: str | Path) -> str:
    """sha256 (hex) of a mesh file's bytes, or of an exported folder's files (names and bytes)."""
    path = Path(path)
    digest = hashlib.sha256()
    if path.is_dir():
        files = [path / name for name in EXPORT_FILES if (path / name).is_file()]
        files += sorted((path / "pieces").glob("*.obj"))
        for file in files:
            digest.update(file.relative_to(path).as_posix().encode() + b"\0")
            digest.update(file.read_bytes())
    else:
        digest.update(path.read_bytes())
    return digest.hexdigest()


def reference_json(obj: ObjectInstance, ref: str) -> dict[str, Any]:
    """The record's ``object`` field for ``obj``, loaded from the reference string ``ref``.

    Library objects: ``{"id"}``. From a file or an exported folder: ``{"id", "path" (absolute),
    "scale", "sha256"}``, plus ``"import"`` (the `import_mesh` options) for a mesh file.
    """
    path = Path(str(ref))
    if obj.source == "library" or not path.exists():
        return {"id": obj.object_id}
    data: dict[str, Any] = {"id": obj.object_id, "path": str(path.resolve()),
                            "scale": float(obj.params.get("scale", 1.0)), "sha256": source_digest(path)}
    if path.is_file() and isinstance(obj.params.get("import"), dict):
        data["import"] = dict(obj.params["import"])
    return data


def load_reference(object_id: str | None = None, path: str | None = None, *, sha256: str | None = None,
                   options: dict[str, Any] | None = None, scale: float | None = None) -> ObjectInstance:
    """Load the object a record names (see `reference_json`), checking that it is the same one.

    Raises:
        ObjectError: the path no longer exists (moved or deleted), its content hash or object id
            differs from the record's, or the reference is not loadable.
    """
    from graspopt.objects.importer import import_mesh, load_exported, load_object

    if path is None:
        if object_id is None:
            raise ObjectError("the record's object names neither an id nor a path")
        return load_object(object_id)
    source = Path(path)
    name = f"object {object_id}" if object_id else "the object"
    if not source.exists():
        content = f" (content sha256 {sha256[:12]})" if sha256 else ""
        raise ObjectError(f"{name}{content} was loaded from {path}, which no longer exists (moved or deleted?); "
                          f"put it back or set object.path in the records to its new place")
    if sha256 is not None:
        now = source_digest(source)
        if now != sha256:
            raise ObjectError(f"{path} has changed since the grasps on {name} were made: its content sha256 is "
                              f"{now[:12]}, the records expect {sha256[:12]}")
    if source.is_dir():
        obj = load_exported(source)
    else:
        options = dict(options or {})
        options.setdefault("scale", scale)
        obj = import_mesh(source, **options)
    if object_id is not None and obj.object_id != object_id:
        raise ObjectError(f"{path} now holds {obj.object_id}, not {object_id} that the records name")
    return obj
