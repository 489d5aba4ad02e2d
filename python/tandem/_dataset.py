"""Dataset directories as `tandem sample sca` / `sample workspace` (and `dataset split`,
`subsample`, `merge`) write them: .npy arrays and a meta.json (docs/GUIDE.md, section 2).
numpy reads them as they are, so this part of the package is plain Python; it adds the
checks the toolchain makes: the format, the row counts, and each array's CRC-32 or
sha256 as meta.json records it.
"""

import hashlib
import json
import os
import zlib

import numpy as np

SCA_FORMAT = "tandem-sca-dataset"
WORKSPACE_FORMAT = "tandem-workspace-dataset"
FORMAT_VERSION = 1
_CHUNK = 1 << 24


def _io_error(path, e):
    """The OSError subclass of `e`, with the toolchain's one-line message."""
    return type(e)(e.errno, f"{path}: cannot read: {e.strerror}") if e.errno else e


def _data_crc32(path):
    """CRC-32 of an .npy file's data bytes (after its header), as meta.json records it."""
    with open(path, "rb") as f:
        # The NPY preamble: magic, version, header length (u16 in version 1, u32 after).
        pre = f.read(8)
        if len(pre) < 8 or pre[:6] != b"\x93NUMPY":
            raise ValueError(f"{path}: not an .npy file")
        size = 2 if pre[6] == 1 else 4
        f.seek(8 + size + int.from_bytes(f.read(size), "little"))
        crc = 0
        while chunk := f.read(_CHUNK):
            crc = zlib.crc32(chunk, crc)
    return crc


def _file_sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


class _Dataset:
    def __init__(self, path, meta, mmap, verify):
        self.path = os.fspath(path)
        self.meta = meta
        self._mmap = "r" if mmap else None
        self._verify = verify

    def _array(self, name, rows, required=True):
        p = os.path.join(self.path, name)
        if not os.path.exists(p):
            if required:
                raise FileNotFoundError(2, f"{p}: cannot read: No such file or directory")
            return None
        if self._verify:
            self._check(name, p)
        try:
            a = np.load(p, mmap_mode=self._mmap, allow_pickle=False)
        except OSError as e:
            raise _io_error(p, e) from None
        except ValueError as e:
            raise ValueError(f"{p}: not a readable .npy array: {e}") from None
        if a.ndim == 0 or a.shape[0] != rows:
            raise ValueError(f"{p}: shape {a.shape}, expected {rows} rows as meta.json says")
        return a

    def _check(self, name, path):
        pass

    def __len__(self):
        return int(self.meta["rows"])


class ScaDataset(_Dataset):
    """A self-collision dataset of one arm pair.

    features: (n, D) float32, the sphere centres of the first arm then the second, xyz
        each, world frame (meta["feature_names"] names the columns);
    labels: (n,) int8, -1 collided, +1 boundary;
    joints: (n, dof1 + dof2) float32 or None (sampled with --keep-joints or --random);
    pairs: (n, 2) uint64 grid indices or None; multiplicity: (n,) uint64 or None (the
    configuration pairs each distinct row stands for); equivalents or None;
    arms: the pair's arm names; meta: meta.json as a dict.
    """

    def __init__(self, path, meta, mmap=False, verify=True):
        super().__init__(path, meta, mmap, verify)
        n = len(self)
        self.features = self._array("features.npy", n)
        self.labels = self._array("labels.npy", n)
        self.joints = self._array("joints.npy", n, required=meta.get("joint_names") is not None)
        self.pairs = self._array("pairs.npy", n, required=bool(meta.get("has_pairs")))
        self.multiplicity = self._array("multiplicity.npy", n, required=bool(meta.get("has_multiplicity")))
        # One row per accepted configuration, not per dataset row.
        self.equivalents = None
        if meta.get("has_equivalents"):
            p = os.path.join(self.path, "equivalents.npy")
            if self._verify:
                self._check("equivalents.npy", p)
            self.equivalents = np.load(p, mmap_mode=self._mmap, allow_pickle=False)
        self.arms = tuple(meta["arms"])
        self.feature_names = list(meta["feature_names"])
        kept = meta["counts"]["kept"]
        counts = {"collided": int(np.count_nonzero(self.labels == -1)),
                  "boundary": int(np.count_nonzero(self.labels == 1))}
        if counts != {k: kept[k] for k in counts} or sum(counts.values()) != n:
            raise ValueError(f"{self.path}/labels.npy: {counts} labels, meta.json counts {kept} kept")

    def _check(self, name, path):
        recorded = (self.meta.get("checksums") or {}).get(name)
        if recorded is None:
            return  # datasets written before tandem recorded checksums
        found = _data_crc32(path)
        if found != int(recorded, 16):
            raise ValueError(
                f"{path}: data checksum mismatch (crc32 recorded {recorded}, computed {found:08x}): "
                "the file was modified or is corrupt"
            )

    def __repr__(self):
        return f"<tandem.ScaDataset {self.path!r}: {len(self)} rows of {self.features.shape[1]} features, arms {self.arms}>"


class WorkspaceDataset(_Dataset):
    """End-effector positions of one arm, in its base frame.

    points: (n, 3) float64; joints: (n, dof) float64 or None; arm: the arm's name;
    meta: meta.json as a dict.
    """

    def __init__(self, path, meta, mmap=False, verify=True):
        super().__init__(path, meta, mmap, verify)
        n = len(self)
        self.points = self._array("points.npy", n)
        self.joints = self._array("joints.npy", n, required=bool(meta.get("has_joints")))
        self.arm = meta["arm"]

    def _check(self, name, path):
        if name == "points.npy":
            found = _file_sha256(path)
            if found != self.meta["points_sha256"]:
                raise ValueError(f"{path}: sha256 {found} differs from meta.json's {self.meta['points_sha256']}")

    def __repr__(self):
        return f"<tandem.WorkspaceDataset {self.path!r}: {len(self)} points of arm {self.arm!r}>"


def load_dataset(path, *, mmap=False, verify=True):
    """Reads a dataset directory: a ScaDataset or a WorkspaceDataset by its meta.json.

    mmap=True maps the arrays read-only instead of reading them (large datasets);
    verify=False skips the checksums (which read every array once more).
    """
    meta_path = os.path.join(os.fspath(path), "meta.json")
    try:
        with open(meta_path, encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise _io_error(meta_path, e) from None
    try:
        meta = json.loads(text)
    except ValueError as e:
        raise ValueError(f"{meta_path}: not JSON: {e}") from None
    kinds = {SCA_FORMAT: ScaDataset, WORKSPACE_FORMAT: WorkspaceDataset}
    fmt = meta.get("format") if isinstance(meta, dict) else None
    if fmt not in kinds:
        raise ValueError(f"{meta_path}: format {fmt!r}, expected {SCA_FORMAT!r} or {WORKSPACE_FORMAT!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{meta_path}: format version {meta.get('format_version')!r} is not supported "
            f"(this package reads version {FORMAT_VERSION})"
        )
    try:
        return kinds[fmt](path, meta, mmap=mmap, verify=verify)
    except KeyError as e:
        raise ValueError(f"{meta_path}: no field {e} (not written by tandem?)") from None
