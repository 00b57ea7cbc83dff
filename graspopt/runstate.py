"""What a resumable output folder was made with, and who is writing it now.

A synthesis folder keeps its batch shards across runs. ``manifest.json`` records the identity of
every batch in it (the config that changes what a batch produces, the seed, a code version and
the content of path-referenced objects); a later run whose identity differs is refused with the
differing keys named, so shards made under another config are never mixed in. ``synthesize.lock``
(pid, host, start time) keeps two runs off one folder; a lock left by a run that died is taken
over with a warning.
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
import socket
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

from graspopt.fileio import atomic_write

LOG = logging.getLogger("graspopt.runstate")
MANIFEST_NAME = "manifest.json"
MANIFEST_FORMAT = "graspopt.synthesize.manifest/1"
LOCK_NAME = "synthesize.lock"
MAX_KEYS_SHOWN = 4


class RunStateError(ValueError):
    """The folder belongs to another config or another live run; the message says what differs."""


@dataclass(frozen=True)
class RunIdentity:
    """What every batch in a folder depends on.

    Attributes:
        batch: nested JSON-able mapping: code version, seed and the batch-relevant config.
        defaults: the same mapping for the default config; a key that a stored manifest lacks is
            taken to have this value (an option added later whose default keeps the old behaviour).
        objects: object reference -> content digest for references that are files or folders
            (library ids carry their own content hash and are not listed).
    """

    batch: dict[str, Any]
    defaults: dict[str, Any]
    objects: dict[str, str]

    @property
    def key(self) -> str:
        """16 hex digits of sha256 over the batch identity (keys sorted)."""
        import hashlib

        return hashlib.sha256(json.dumps(self.batch, sort_keys=True).encode()).hexdigest()[:16]


def flatten(mapping: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}``; lists and scalars are leaves."""
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            flat.update(flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def identity_differences(stored: dict[str, Any], current: dict[str, Any], defaults: dict[str, Any]) -> list[str]:
    """``key: stored -> current`` for every leaf that differs; a key missing from ``stored`` is
    compared as its default value."""
    old, new, base = flatten(stored), flatten(current), flatten(defaults)
    missing = object()
    differences = []
    for key in sorted(set(old) | set(new)):
        before = old.get(key, base.get(key, missing))
        after = new.get(key, missing)
        if before is missing or after is missing or _canonical(before) != _canonical(after):
            shown = "(absent)" if before is missing else json.dumps(before)
            now = "(absent)" if after is missing else json.dumps(after)
            differences.append(f"{key.removeprefix('config.')}: {shown} -> {now}")
    return differences


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True)


def _describe(out: Path, differences: list[str]) -> str:
    shown = "; ".join(differences[:MAX_KEYS_SHOWN])
    more = f" (and {len(differences) - MAX_KEYS_SHOWN} more)" if len(differences) > MAX_KEYS_SHOWN else ""
    return (f"{out} holds shards made with another config ({shown}{more}); use another --out, "
            f"or delete {out / 'shards'} and {out / MANIFEST_NAME} to start over")


def has_shards(out: Path) -> bool:
    return any((out / "shards").glob("*/*/batch_*.json"))


def read_manifest(out: Path) -> dict[str, Any] | None:
    path = out / MANIFEST_NAME
    if not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise RunStateError(f"{path} is unreadable ({error}); restore it or delete the folder's shards") from None
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT or "batch" not in manifest:
        raise RunStateError(f"{path} is not a {MANIFEST_FORMAT} manifest")
    return manifest


def write_manifest(out: Path, identity: RunIdentity, objects: dict[str, str]) -> Path:
    manifest = {"format": MANIFEST_FORMAT, "key": identity.key, "batch": identity.batch,
                "objects": dict(sorted(objects.items())),
                "note": "identity of every shard in this folder; graspopt.synthesize refuses to mix another"}
    return atomic_write(out / MANIFEST_NAME, json.dumps(manifest, indent=1) + "\n")


def legacy_identity(out: Path, code: str, excluded: tuple[str, ...]) -> dict[str, Any] | None:
    """The batch identity that a folder made before manifests existed reports in its summary.json
    (``{"seed", "config"}``, written by every run of that code, ``code``), without ``excluded``
    config keys; None if it has a manifest or no readable summary."""
    path = out / "summary.json"
    if (out / MANIFEST_NAME).is_file() or not path.is_file():
        return None
    try:
        summary = json.loads(path.read_text())
        values = {k: v for k, v in summary["config"].items() if k not in excluded}
        return {"code": code, "seed": summary["seed"], "config": values}
    except (ValueError, KeyError, TypeError, AttributeError):
        return None


def claim_folder(out: Path, identity: RunIdentity, legacy: dict[str, Any] | None = None) -> dict[str, Any]:
    """Check that ``out`` holds only batches of ``identity`` and record it there.

    Args:
        out: the output folder (created by the caller).
        identity: this run's identity.
        legacy: for a folder with shards but no manifest (made before manifests existed), the
            batch identity its ``summary.json`` reports, or None if it has none.

    Returns:
        The manifest now in ``out`` (objects of earlier runs kept, this run's added).

    Raises:
        RunStateError: the stored identity or an object's content differs (naming the keys), or
            shards exist with nothing to tell what made them.
    """
    manifest = read_manifest(out)
    objects = dict(identity.objects)
    if manifest is None and has_shards(out):
        if legacy is None:
            raise RunStateError(f"{out} has shards but neither {MANIFEST_NAME} nor summary.json to tell which "
                                f"config made them; use another --out, or delete {out / 'shards'}")
        manifest = {"batch": legacy, "objects": {}}
        LOG.warning("%s: no %s; adopting its shards after checking the config in its summary.json", out, MANIFEST_NAME)
    if manifest is not None and has_shards(out):
        differences = identity_differences(manifest["batch"], identity.batch, identity.defaults)
        stored_objects = manifest.get("objects") or {}
        differences += [f"object {ref}: content {stored_objects[ref][:12]} -> {digest[:12]}"
                        for ref, digest in sorted(identity.objects.items())
                        if ref in stored_objects and stored_objects[ref] != digest]
        if differences:
            raise RunStateError(_describe(out, differences))
        objects = {**stored_objects, **objects}
    write_manifest(out, identity, objects)
    return read_manifest(out) or {}


@dataclass(frozen=True)
class LockOwner:
    pid: int
    host: str
    started_utc: str

    def __str__(self) -> str:
        return f"pid {self.pid} on {self.host}, since {self.started_utc}"


def _read_owner(fd: int) -> LockOwner | None:
    os.lseek(fd, 0, os.SEEK_SET)
    text = os.read(fd, 4096).decode("utf-8", "replace")
    try:
        data = json.loads(text)
        return LockOwner(int(data["pid"]), str(data["host"]), str(data.get("started_utc", "?")))
    except (ValueError, KeyError, TypeError):
        return None


def pid_alive(pid: int) -> bool:
    """Whether a process with this id exists on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextmanager
def run_lock(out: Path) -> Iterator[LockOwner]:
    """Hold ``out/synthesize.lock`` for the block (an exclusive ``flock`` plus owner pid and host).

    A lock file whose flock is free was left by a run that died (the kernel drops the flock with
    its process): on this host it is taken over with a warning; one naming another host is
    refused, because whether that run still lives cannot be checked from here.

    Raises:
        RunStateError: another live run holds the folder, or a lock from another host is there.
    """
    path = Path(out) / LOCK_NAME
    me = LockOwner(os.getpid(), socket.gethostname(), time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = _read_owner(fd)
            os.close(fd)
            raise RunStateError(f"{out} is in use by another synthesize run ({owner or 'owner unknown'}); "
                                f"wait for it to finish or use another --out") from None
        try:
            same_file = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same_file = False
        if same_file:
            break
        os.close(fd)  # the holder released (unlinked) it between our open and flock: try again
    try:
        previous = _read_owner(fd)
        if previous is not None and previous.host != me.host:
            raise RunStateError(f"{path} names a run on another host ({previous}); if that run is gone, "
                                f"delete the lock file")
        if previous is not None:
            state = "still running but not holding it" if pid_alive(previous.pid) else "no longer running"
            LOG.warning("taking over the lock of %s (%s)", previous, state)
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, json.dumps({"pid": me.pid, "host": me.host, "started_utc": me.started_utc,
                                 "command": " ".join(sys.argv)}).encode())
        os.fsync(fd)
    except BaseException:
        os.close(fd)
        raise
    try:
        yield me
    finally:
        try:
            path.unlink()
        finally:
            os.close(fd)
