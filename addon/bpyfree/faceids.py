"""Face ids: how each evaluated triangle finds the original face its results go back to.

Before evaluation every editable mesh k gets the INT FACE attribute `luxmap_face_id` with
the ids 1 + starts[k] … starts[k] + counts[k] (one per face, in face order; 0 is "no id");
modifiers and geometry nodes carry it to the evaluated faces, and `FaceIds.decode` turns an
id back into (mesh, face). Ids are int32: meshes past 2^31 − 1 faces in all get none (their
results go to generated meshes). The empty `FaceIds()` is what the render engine uses (no
way back). bpy-free; export.FaceIdStamp writes and removes the attribute.
"""

from __future__ import annotations

import numpy as np

FACE_ID_ATTR = "luxmap_face_id"
MAX_FACE_ID = 2**31 - 1


class FaceIds:
    """The id ranges handed out so far: mesh names, first id − 1 and face count of each."""

    def __init__(self):
        self.names: list[str] = []
        self._starts: list[int] = []
        self._counts: list[int] = []
        self.total = 0  # ids handed out
        self._arrays = None

    def add(self, name: str, n_faces: int) -> np.ndarray | None:
        """The next `n_faces` ids (int32) for mesh `name`, or None when they would not fit."""
        offset = self.total
        if offset + n_faces + 1 >= MAX_FACE_ID:
            return None
        self.names.append(name)
        self._starts.append(offset)
        self._counts.append(n_faces)
        self.total += n_faces
        self._arrays = None
        return np.arange(offset + 1, offset + n_faces + 1, dtype=np.int32)

    def _as_arrays(self):
        if self._arrays is None:
            self._arrays = (
                np.asarray(self._starts, dtype=np.int64),
                np.asarray(self._counts, dtype=np.int64),
            )
        return self._arrays

    @property
    def starts(self) -> np.ndarray:
        return self._as_arrays()[0]

    @property
    def counts(self) -> np.ndarray:
        return self._as_arrays()[1]

    def decode(self, ids: np.ndarray):
        """(mesh index, face index, valid) for stamped ids (0 or out of range: not valid)."""
        starts, counts = self._as_arrays()
        g = np.asarray(ids).astype(np.int64) - 1
        k = np.searchsorted(starts, g, side="right") - 1
        valid = (g >= 0) & (k >= 0)
        kk = np.where(valid, k, 0)
        face = g - (starts[kk] if len(starts) else 0)
        if len(counts):
            valid &= face < counts[kk]
        else:
            valid &= False
        return kk, face, valid
