"""One module per ``kctrack`` command that uses keypoints; :mod:`kctrack.cli` registers them."""
