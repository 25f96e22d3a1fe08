"""The camera/projector scanner: from light on a face to texture and range points.

Takes meshes lit by the (6,2)-BCSL patterns (simulated) or a rig's recorded raw NTSC fields;
gives the `captures` file, and per frame a texture image and triangulated range points
(paper Sec. 3.1). Holds the (b,s)-BCSL code, the rig and its calibration, the raw-field
simulator, decoding with boundary tracking, triangulation, and the scan-folder format of
other scanners.
"""
