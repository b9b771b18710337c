"""The virtual head: meshes, MPEG-4 feature points, spline-curve animation, rendering, video."""
