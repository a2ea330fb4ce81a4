"""The pure layer: NumPy only, no bpy and no gpu (tests/test_layers.py holds it to that).

What a frame is (camera, points, the chain's settings), the NumPy reference of every AO
stage, the contact term's coefficients, colour maps, demo scenes, image files and the
preparation of imported points. It runs and tests in plain Python in milliseconds."""
