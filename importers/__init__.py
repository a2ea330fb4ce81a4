"""File readers (no bpy): every reader returns a PointSet."""
