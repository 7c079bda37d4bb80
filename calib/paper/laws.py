"""The two laws of the paper reproduced here (Batista & Carlson 1998), as law objects."""

from __future__ import annotations

from calib.laws import MODEL_I, MODEL_II

#: their keys, in the order the paper treats them
I, II = MODEL_I.key, MODEL_II.key
LAWS = (I, II)
